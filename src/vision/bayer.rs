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
    // Interior rows work on three row slices, in passes over whole rows of sums (these
    // vectorise; this runs on every frame of the twin's Bayer sensor); the border ring mirrors.
    let mut sums = RowSums::new(w);
    for v in 1..h.saturating_sub(1) {
        let (up, row, down) = (
            &raw[(v - 1) * w..v * w],
            &raw[v * w..(v + 1) * w],
            &raw[(v + 1) * w..(v + 2) * w],
        );
        let o = &mut buf[3 * v * w..3 * (v + 1) * w];
        sums.fill(up, row, down);
        sums.interior_row(row, v % 2 == 0, o);
    }
    let border = (0..w).flat_map(|u| [(u, 0), (u, h - 1)]);
    let sides = (1..h.saturating_sub(1)).flat_map(|v| [(0, v), (w - 1, v)]);
    for (u, v) in border.chain(sides) {
        let i = 3 * (v * w + u);
        buf[i..i + 3].copy_from_slice(&border_pixel(raw, w, h, u, v));
    }
    out
}

/// One interior row's neighbour means, each over the whole row (index = column; columns 0
/// and w − 1 unused): along the row, along the column, the four edge and the four diagonal
/// neighbours, each rounded half up as [`avg`] does.
struct RowSums {
    row2: Vec<u8>,
    col2: Vec<u8>,
    edge4: Vec<u8>,
    diag4: Vec<u8>,
    /// up + down per column (u16: the sum of two samples).
    vertical: Vec<u16>,
}

impl RowSums {
    fn new(w: usize) -> Self {
        RowSums {
            row2: vec![0; w],
            col2: vec![0; w],
            edge4: vec![0; w],
            diag4: vec![0; w],
            vertical: vec![0; w],
        }
    }

    /// The means of the row `row` between `up` and `down`.
    fn fill(&mut self, up: &[u8], row: &[u8], down: &[u8]) {
        let w = row.len();
        if w < 3 {
            return;
        }
        // Indexed loops over slices cut to one length: no bounds checks, and they vectorise.
        let (vertical, up, down) = (&mut self.vertical[..w], &up[..w], &down[..w]);
        for i in 0..w {
            vertical[i] = up[i] as u16 + down[i] as u16;
        }
        let col2 = &mut self.col2[..w];
        for i in 0..w {
            col2[i] = ((vertical[i] + 1) >> 1) as u8;
        }
        let n = w - 2;
        let (left, right) = (&row[..n], &row[2..2 + n]);
        let (vl, vm, vr) = (&vertical[..n], &vertical[1..1 + n], &vertical[2..2 + n]);
        let (row2, edge4, diag4) = (
            &mut self.row2[1..1 + n],
            &mut self.edge4[1..1 + n],
            &mut self.diag4[1..1 + n],
        );
        for i in 0..n {
            let h = left[i] as u16 + right[i] as u16;
            row2[i] = ((h + 1) >> 1) as u8;
            edge4[i] = ((h + vm[i] + 2) >> 2) as u8;
            diag4[i] = ((vl[i] + vr[i] + 2) >> 2) as u8;
        }
    }

    /// The interior pixels (columns 1 to w − 2) of one row of the demosaic into `o` (the
    /// row's RGB bytes). A red row holds red at even columns, green at odd ones; a blue row
    /// green at even, blue at odd: red sites at (even, even), blue at (odd, odd).
    fn interior_row(&self, row: &[u8], red_row: bool, o: &mut [u8]) {
        let w = row.len();
        if w < 3 {
            return;
        }
        let px = |u: usize| -> [u8; 3] {
            let colour_site = (u % 2 == 0) == red_row;
            match (colour_site, red_row) {
                (true, true) => [row[u], self.edge4[u], self.diag4[u]],
                (true, false) => [self.diag4[u], self.edge4[u], row[u]],
                (false, true) => [self.row2[u], row[u], self.col2[u]],
                (false, false) => [self.col2[u], row[u], self.row2[u]],
            }
        };
        // Column 1, then pairs (even, odd) with no branch on the site, then the last odd one.
        o[3..6].copy_from_slice(&px(1));
        let pairs_end = 2 + (w - 3) / 2 * 2;
        let k = (pairs_end - 2) / 2;
        let out = &mut o[6..6 + 6 * k];
        let (r, r2, c2, e4, d4) = (
            &row[2..2 + 2 * k],
            &self.row2[2..2 + 2 * k],
            &self.col2[2..2 + 2 * k],
            &self.edge4[2..2 + 2 * k],
            &self.diag4[2..2 + 2 * k],
        );
        if red_row {
            for j in 0..k {
                let (e, d) = (2 * j, 2 * j + 1);
                out[6 * j..6 * j + 6].copy_from_slice(&[r[e], e4[e], d4[e], r2[d], r[d], c2[d]]);
            }
        } else {
            for j in 0..k {
                let (e, d) = (2 * j, 2 * j + 1);
                out[6 * j..6 * j + 6].copy_from_slice(&[c2[e], r[e], r2[e], d4[d], e4[d], r[d]]);
            }
        }
        if pairs_end < w - 1 {
            o[3 * pairs_end..3 * pairs_end + 3].copy_from_slice(&px(pairs_end));
        }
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
        let sizes = [
            (8usize, 6usize),
            (9, 7),
            (2, 2),
            (3, 1),
            (1, 4),
            (3, 3),
            (4, 4),
            (65, 48),
        ];
        for (w, h) in sizes {
            // Every byte value, in an order with no short period (97 and 256 are coprime;
            // the xor breaks the rows' alignment).
            let raw: Vec<u8> = (0..w * h)
                .map(|i| ((i * 97 % 256) ^ (i / w * 31 % 256)) as u8)
                .collect();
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
