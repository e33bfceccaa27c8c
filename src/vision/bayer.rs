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
    if w == 0 || h == 0 {
        return out;
    }
    let buf: &mut [u8] = &mut out;
    // Interior rows work on three row slices (one bounds check per row, not per tap: this
    // runs on every frame of the twin's Bayer sensor); the border ring mirrors.
    for v in 1..h.saturating_sub(1) {
        let (up, row, down) = (
            &raw[(v - 1) * w..v * w],
            &raw[v * w..(v + 1) * w],
            &raw[(v + 1) * w..(v + 2) * w],
        );
        let o = &mut buf[3 * v * w..3 * (v + 1) * w];
        if v % 2 == 0 {
            interior_row::<true>(up, row, down, o);
        } else {
            interior_row::<false>(up, row, down, o);
        }
    }
    let border = (0..w).flat_map(|u| [(u, 0), (u, h - 1)]);
    let sides = (1..h.saturating_sub(1)).flat_map(|v| [(0, v), (w - 1, v)]);
    for (u, v) in border.chain(sides) {
        let i = 3 * (v * w + u);
        buf[i..i + 3].copy_from_slice(&border_pixel(raw, w, h, u, v));
    }
    out
}

/// The interior pixels (columns 1 to w − 2) of one row of the demosaic, from the mosaic rows
/// above, at and below it. A red row (even v) holds red at even columns, green at odd ones; a
/// blue row green at even, blue at odd. The row's kind is a constant, so the column loop has
/// no branch on the site.
fn interior_row<const RED_ROW: bool>(up: &[u8], row: &[u8], down: &[u8], o: &mut [u8]) {
    let w = row.len();
    let x = |r: &[u8], j: usize| r[j] as u32;
    for u in 1..w - 1 {
        let own = row[u];
        let row2 = x(row, u - 1) + x(row, u + 1);
        let col2 = x(up, u) + x(down, u);
        // Red sites at (even, even), blue at (odd, odd): the column's parity is the row's.
        let px = if (u % 2 == 0) == RED_ROW {
            let diag = avg(
                x(up, u - 1) + x(up, u + 1) + x(down, u - 1) + x(down, u + 1),
                4,
            );
            let green = avg(row2 + col2, 4);
            if RED_ROW {
                [own, green, diag]
            } else {
                [diag, green, own]
            }
        } else if RED_ROW {
            [avg(row2, 2), own, avg(col2, 2)]
        } else {
            [avg(col2, 2), own, avg(row2, 2)]
        };
        o[3 * u..3 * u + 3].copy_from_slice(&px);
    }
}

/// The mean of `n` samples summing to `s`, rounded half up.
fn avg(s: u32, n: u32) -> u8 {
    ((s + n / 2) / n) as u8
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

    /// The row-slice interior is the per-pixel rule of the module docs (the border ring's
    /// mirrored neighbours are the plain ones inside), on odd and even sizes.
    #[test]
    fn the_fast_interior_is_the_per_pixel_rule() {
        for (w, h) in [(8usize, 6usize), (9, 7), (2, 2), (3, 1), (1, 4)] {
            let raw: Vec<u8> = (0..w * h).map(|i| (i * 97 % 256) as u8).collect();
            let fast = demosaic_bilinear(&raw, w as u32, h as u32);
            for v in 0..h {
                for u in 0..w {
                    let want = border_pixel(&raw, w, h, u, v);
                    assert_eq!(
                        fast.get_pixel(u as u32, v as u32).0,
                        want,
                        "({u}, {v}) of {w}×{h}"
                    );
                }
            }
        }
    }
}
