//! The Bayer colour filter of a one-chip colour camera (the paper's Flea2): an RGGB mosaic
//! and the bilinear demosaic that makes RGB frames of it.
//!
//! Each sensor pixel sees one channel: red at (even column, even row), blue at (odd, odd),
//! green at the other two ([`site_channel`]). Bilinear demosaicing keeps each pixel's own
//! sample and fills its two missing channels with the mean of the nearest samples of that
//! channel: green at a red or blue site from its 4 edge neighbours, red or blue at a green site
//! from the 2 neighbours along the row or the column that has them, red at a blue site (and
//! blue at a red one) from the 4 diagonal neighbours. Image borders mirror.
//!
//! So the raw mosaic is recoverable from a demosaiced frame ([`mosaic_of`]): each pixel's
//! channel of its own site. A small light's centroid in a demosaiced channel is the centroid
//! of that channel's samples alone (a period-2 lattice for red and blue: measured, 0.1 px off
//! for a cyan LED of 2 px radius), which is why the LED detector refines on the mosaic.
//! Written by hand: `image`/`imageproc` have no Bayer support, and the crates that demosaic
//! (e.g. `bayer`) would add a dependency for thirty lines.

use image::RgbImage;

/// The channel (0 red, 1 green, 2 blue) a pixel of an RGGB mosaic sees.
pub fn site_channel(u: usize, v: usize) -> usize {
    match (u % 2, v % 2) {
        (0, 0) => 0,
        (1, 1) => 2,
        _ => 1,
    }
}

/// Bilinear demosaic of an RGGB mosaic (`width × height` samples, row-major) into RGB.
pub fn demosaic_bilinear(raw: &[u8], width: u32, height: u32) -> RgbImage {
    let (w, h) = (width as usize, height as usize);
    debug_assert_eq!(raw.len(), w * h);
    let mut out = RgbImage::new(width, height);
    let buf: &mut [u8] = &mut out;
    // Interior pixels index their neighbours directly; the border ring mirrors.
    for v in 0..h {
        let interior_row = v >= 1 && v + 1 < h;
        for u in 0..w {
            let rgb = if interior_row && u >= 1 && u + 1 < w {
                let i = v * w + u;
                let x = |j: usize| raw[j] as u32;
                let (up, down) = (i - w, i + w);
                let edge4 = x(i - 1) + x(i + 1) + x(up) + x(down);
                let diag4 = x(up - 1) + x(up + 1) + x(down - 1) + x(down + 1);
                let row2 = x(i - 1) + x(i + 1);
                let col2 = x(up) + x(down);
                combine(site_channel(u, v), v, x(i), edge4, diag4, row2, col2)
            } else {
                border_pixel(raw, w, h, u, v)
            };
            buf[3 * (v * w + u)..3 * (v * w + u) + 3].copy_from_slice(&rgb);
        }
    }
    out
}

/// One demosaiced pixel from its own sample and its neighbours' sums (module docs).
fn combine(
    site: usize,
    v: usize,
    own: u32,
    edge4: u32,
    diag4: u32,
    row2: u32,
    col2: u32,
) -> [u8; 3] {
    let avg = |s: u32, n: u32| ((s + n / 2) / n) as u8;
    match site {
        0 => [own as u8, avg(edge4, 4), avg(diag4, 4)],
        2 => [avg(diag4, 4), avg(edge4, 4), own as u8],
        // Green on a red row (even v): red along the row, blue along the column.
        _ if v % 2 == 0 => [avg(row2, 2), own as u8, avg(col2, 2)],
        _ => [avg(col2, 2), own as u8, avg(row2, 2)],
    }
}

/// A pixel of the border ring: neighbours across the border mirrored (…, 1, 0, 1, …,
/// n−2, n−1, n−2, …), so that each is one inside at the same distance, of the same channel.
fn border_pixel(raw: &[u8], w: usize, h: usize, u: usize, v: usize) -> [u8; 3] {
    let mirror = |i: isize, n: usize| -> usize {
        let n = n as isize;
        if n == 1 {
            return 0;
        }
        let i = i.abs();
        (if i >= n { 2 * (n - 1) - i } else { i }) as usize
    };
    let at = |du: isize, dv: isize| {
        raw[mirror(v as isize + dv, h) * w + mirror(u as isize + du, w)] as u32
    };
    combine(
        site_channel(u, v),
        v,
        at(0, 0),
        at(-1, 0) + at(1, 0) + at(0, -1) + at(0, 1),
        at(-1, -1) + at(1, -1) + at(-1, 1) + at(1, 1),
        at(-1, 0) + at(1, 0),
        at(0, -1) + at(0, 1),
    )
}

/// The RGGB mosaic behind a bilinear-demosaiced frame: each pixel's value of its own site's
/// channel (exact: the demosaic keeps those samples).
pub fn mosaic_of(frame: &RgbImage) -> Vec<u8> {
    let w = frame.width() as usize;
    frame
        .as_raw()
        .chunks_exact(3)
        .enumerate()
        .map(|(i, px)| px[site_channel(i % w, i / w)])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mosaic_survives_the_demosaic_and_flat_colour_stays_flat() {
        let (w, h) = (7u32, 5u32);
        let raw: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8).collect();
        assert_eq!(mosaic_of(&demosaic_bilinear(&raw, w, h)), raw);
        // A flat colour (R 200, G 120, B 40) mosaiced and demosaiced is the same colour.
        let flat: Vec<u8> = (0..h as usize)
            .flat_map(|v| (0..w as usize).map(move |u| [200, 120, 40][site_channel(u, v)]))
            .collect();
        let rgb = demosaic_bilinear(&flat, w, h);
        assert!(rgb.pixels().all(|p| p.0 == [200, 120, 40]));
    }
}
