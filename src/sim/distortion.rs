//! The true lens, applied exactly: a pinhole render remapped through a CAHVOR model.
//!
//! The GPU draws a linear (pinhole) view with the true model's own axes, supersampled and with
//! a margin. Every sensor pixel is then split into 2×2 sub-pixels; each sub-pixel's ray from
//! the true CAHVOR model ([`Cahvor::unproject`]) is projected into that view, and the
//! bilinear samples there are averaged — so the frame has the true model's distortion, to the
//! precision of the inverse ray (< 1e-9), and each pixel integrates its area as a sensor does.
//! The lookup table is made once per camera.

use image::RgbImage;
use nalgebra::Vector3;

use super::sensor::LinearImage;
use super::view::PinholeView;
use crate::camera::{Cahvor, Intrinsics, Pinhole};
use crate::error::Result;

/// A per-camera lookup table from sensor sub-pixels to render-image positions.
#[derive(Debug, Clone)]
pub struct DistortionMap {
    /// The render view the map samples.
    pub view: PinholeView,
    width: u32,
    height: u32,
    /// 4 bilinear taps per sensor pixel, row-major.
    taps: Vec<Tap>,
    /// Per sensor row, the render rows its taps read (`first..end`).
    row_spans: Vec<(u32, u32)>,
}

/// One bilinear sample of the render: the index of its top-left pixel and the weights.
#[derive(Debug, Clone, Copy)]
struct Tap {
    index: u32,
    fx: f32,
    fy: f32,
}

impl DistortionMap {
    /// Builds the map for `model` and a `width × height` sensor, with the render view
    /// supersampled `scale` times and large enough to hold every sensor ray.
    pub fn new(model: &Cahvor, width: u32, height: u32, scale: f64) -> Result<Self> {
        let pin = Pinhole::from_cahv(&model.cahv())?;
        let cam = pin.camera_from_world;
        // Rays of the sub-pixels, as linear-view pixel positions (before scaling).
        let mut lin = Vec::with_capacity((width * height * 4) as usize);
        let (mut lo_u, mut lo_v, mut hi_u, mut hi_v) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for v in 0..height {
            for u in 0..width {
                for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let ray =
                        model.unproject(&nalgebra::Vector2::new(u as f64 + du, v as f64 + dv));
                    let p: Vector3<f64> = cam.rotation * ray.direction;
                    let (x, y) = (
                        pin.k.fx * p.x / p.z + pin.k.cx,
                        pin.k.fy * p.y / p.z + pin.k.cy,
                    );
                    lo_u = lo_u.min(x);
                    hi_u = hi_u.max(x);
                    lo_v = lo_v.min(y);
                    hi_v = hi_v.max(y);
                    lin.push((x, y));
                }
            }
        }
        // The render view: the same axes, scaled, shifted so that [lo, hi] ± 2 px fits.
        let margin = 2.0;
        let (ou, ov) = (lo_u - margin, lo_v - margin);
        let rw = ((hi_u - lo_u + 2.0 * margin) * scale).ceil() as u32 + 1;
        let rh = ((hi_v - lo_v + 2.0 * margin) * scale).ceil() as u32 + 1;
        // Render pixel r relates to linear position x by x = ou + (r + ½)/scale − ½.
        let to_render = |x: f64, o: f64| ((x - o + 0.5) * scale - 0.5) as f32;
        let view = PinholeView {
            k: Intrinsics {
                fx: pin.k.fx * scale,
                fy: pin.k.fy * scale,
                cx: (pin.k.cx - ou + 0.5) * scale - 0.5,
                cy: (pin.k.cy - ov + 0.5) * scale - 0.5,
            },
            width: rw,
            height: rh,
            camera_from_world: cam,
        };
        // Precomputed taps: the render position clamped so that its 2 × 2 neighbourhood is in
        // the image (the margin keeps real rays well inside).
        let taps: Vec<Tap> = lin
            .iter()
            .map(|&(x, y)| {
                let x = to_render(x, ou).clamp(0.0, (rw - 2) as f32);
                let y = to_render(y, ov).clamp(0.0, (rh - 2) as f32);
                let (x0, y0) = (x as u32, y as u32);
                Tap {
                    index: y0 * rw + x0,
                    fx: x - x0 as f32,
                    fy: y - y0 as f32,
                }
            })
            .collect::<Vec<Tap>>();
        let row_spans = taps
            .chunks(4 * width as usize)
            .map(|row| {
                row.iter().fold((u32::MAX, 0), |(lo, hi), t| {
                    let y = t.index / rw;
                    (lo.min(y), hi.max(y + 2))
                })
            })
            .collect();
        Ok(DistortionMap {
            view,
            width,
            height,
            taps,
            row_spans,
        })
    }

    /// The render rectangle `(x, y, w, h)` that the sensor pixels of `rect` (same form) sample.
    pub fn render_rect(&self, rect: (u32, u32, u32, u32)) -> (u32, u32, u32, u32) {
        let rw = self.view.width;
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
        for v in rect.1..(rect.1 + rect.3).min(self.height) {
            for u in rect.0..(rect.0 + rect.2).min(self.width) {
                for t in &self.taps[4 * (v * self.width + u) as usize..][..4] {
                    let (x, y) = (t.index % rw, t.index / rw);
                    x0 = x0.min(x);
                    y0 = y0.min(y);
                    x1 = x1.max(x + 1);
                    y1 = y1.max(y + 1);
                }
            }
        }
        if x0 > x1 {
            return (0, 0, 1, 1);
        }
        (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
    }

    /// Remaps only the sensor pixels of `rect` from `region`, a render of the rectangle
    /// [`DistortionMap::render_rect`] gave for it (whose top-left corner is `region_origin`),
    /// into `out`.
    pub fn apply_linear_region(
        &self,
        region: &RgbImage,
        region_origin: (u32, u32),
        rect: (u32, u32, u32, u32),
        out: &mut LinearImage,
    ) {
        let (rx, ry, rw_full) = (region_origin.0, region_origin.1, self.view.width);
        let (gw, gh) = region.dimensions();
        let raw = region.as_raw();
        for v in rect.1..(rect.1 + rect.3).min(self.height) {
            for u in rect.0..(rect.0 + rect.2).min(self.width) {
                let i = (v * self.width + u) as usize;
                let mut acc = [0f32; 3];
                for t in &self.taps[4 * i..4 * i + 4] {
                    let (x, y) = (t.index % rw_full - rx, t.index / rw_full - ry);
                    let (x1, y1) = ((x + 1).min(gw - 1), (y + 1).min(gh - 1));
                    let at =
                        |xx: u32, yy: u32, c: usize| raw[3 * (yy * gw + xx) as usize + c] as f32;
                    for (c, a) in acc.iter_mut().enumerate() {
                        let top = at(x, y, c) * (1.0 - t.fx) + at(x1, y, c) * t.fx;
                        let bottom = at(x, y1, c) * (1.0 - t.fx) + at(x1, y1, c) * t.fx;
                        *a += top * (1.0 - t.fy) + bottom * t.fy;
                    }
                }
                for (c, a) in acc.iter().enumerate() {
                    out.data[3 * i + c] = a / 4.0;
                }
            }
        }
    }

    /// Redoes, in `out` (the remap of an earlier render of the same size), the sensor pixels
    /// that sample the rectangle `(x, y, w, h)` of `render`, the only one that changed. Each
    /// pixel is as [`DistortionMap::apply_linear`] makes it.
    pub fn update_linear(
        &self,
        render: &RgbImage,
        rect: (u32, u32, u32, u32),
        out: &mut LinearImage,
    ) {
        let rw = render.width() as usize;
        let raw = render.as_raw();
        let (x0, y0, x1, y1) = (rect.0, rect.1, rect.0 + rect.2, rect.1 + rect.3);
        let n = self.width as usize;
        for (v, &(lo, hi)) in self.row_spans.iter().enumerate() {
            if hi <= y0 || lo >= y1 {
                continue;
            }
            let taps = &self.taps[4 * v * n..][..4 * n];
            for (u, t4) in taps.chunks_exact(4).enumerate() {
                // A tap reads the 2 × 2 render pixels from its index.
                let touched = t4.iter().any(|t| {
                    let (x, y) = (t.index % rw as u32, t.index / rw as u32);
                    x + 1 >= x0 && x < x1 && y + 1 >= y0 && y < y1
                });
                if touched {
                    let i = 3 * (v * n + u);
                    out.data[i..i + 3].copy_from_slice(&sample(raw, rw, t4));
                }
            }
        }
    }

    /// The sensor image: each pixel the mean of its four sub-pixel samples of `render`.
    pub fn apply(&self, render: &RgbImage) -> RgbImage {
        self.apply_linear(render).to_rgb8()
    }

    /// As [`DistortionMap::apply`], unrounded (grey levels as floats), for the sensor model.
    pub fn apply_linear(&self, render: &RgbImage) -> LinearImage {
        use rayon::prelude::*;
        assert_eq!(
            render.dimensions(),
            (self.view.width, self.view.height),
            "render of the wrong size"
        );
        let rw = render.width() as usize;
        let raw = render.as_raw();
        let n = (self.width * self.height) as usize;
        let mut data = vec![0f32; 3 * n];
        let row = 3 * self.width as usize;
        data.par_chunks_mut(row)
            .enumerate()
            .for_each(|(v, out_row)| {
                let taps = &self.taps[4 * v * self.width as usize..][..4 * self.width as usize];
                for (px, t4) in out_row.chunks_exact_mut(3).zip(taps.chunks_exact(4)) {
                    px.copy_from_slice(&sample(raw, rw, t4));
                }
            });
        LinearImage {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

/// One sensor pixel: the mean of the bilinear samples of its four taps in `raw` (an RGB
/// render `rw` pixels wide), per channel.
fn sample(raw: &[u8], rw: usize, t4: &[Tap]) -> [f32; 3] {
    let mut acc = [0f32; 3];
    for t in t4 {
        let i = 3 * t.index as usize;
        let j = i + 3 * rw;
        let (fx, fy) = (t.fx, t.fy);
        for (c, a) in acc.iter_mut().enumerate() {
            let top = raw[i + c] as f32 * (1.0 - fx) + raw[i + 3 + c] as f32 * fx;
            let bottom = raw[j + c] as f32 * (1.0 - fx) + raw[j + 3 + c] as f32 * fx;
            *a += top * (1.0 - fy) + bottom * fy;
        }
    }
    acc.map(|a| a / 4.0)
}
