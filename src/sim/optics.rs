//! The lens between the cell and the sensor: vignetting, and the glare (bloom) the LED's true
//! brightness makes around its image.
//!
//! - **Vignetting.** A lens passes less light to the image's edges than to its centre (the
//!   cos⁴ law of the field angle, plus the lens barrel's own shading). The twin scales every
//!   pixel's light by the relative illumination `V = 1 / (1 + α² ρ²)²`, with
//!   `ρ² = ((u − cx)/fx)² + ((v − cy)/fy)²` the squared tangent of the pixel's field angle:
//!   the cos⁴ law of a field angle scaled by α, chosen so that the farthest corner receives
//!   `1 − vignetting_corner` of the centre's light (`α² ρ_c² = 1/√(1 − corner) − 1`). Room
//!   light, LED and mirror images are all dimmed alike: it is the lens, not the scene.
//! - **Bloom.** A lens scatters a small fraction of each point's light into a wide halo
//!   (veiling glare, the glow around a bright lamp). Only the LED is bright enough for it to
//!   show: it is many times brighter than the sensor's full scale (`led.radiance_dn`), and
//!   `bloom_fraction` of that true light is spread as a Gaussian of `bloom_sigma_px` around
//!   each pixel of its image. The halo blinks with the LED and is symmetric about it, but it
//!   lifts the LED's graded rim into the clipped core, whose edge then falls on whole pixels:
//!   on noise-free rendered frames the detected centre moves by up to 0.09 px (0.07 px
//!   without it; tests/sim_twin.rs).
//!
//! Defocus is not modelled: at the default lens (6 mm focal length — 812 px at the Flea2's
//! 7.4 µm pixels — f/2.8, focused at 1.2 m) the thin lens's blur circle is under 0.3 px
//! across between 1.0 and 1.5 m from the camera (0.09 px at the fixture, 1.28 m away;
//! docs/findings.md), under the pixel's own footprint. The detectors are tested on
//! defocused synthetic frames instead (tests/vision_bayer.rs, tests/vision_fiducial.rs).

use serde::Deserialize;

use super::sensor::LinearImage;
use crate::design::in_range;
use crate::error::Result;

/// `[optics]` of a scene: vignetting and the LED's bloom. Every key optional; by default the
/// lens is ideal (no vignetting, no bloom).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpticsSpec {
    /// Fraction of the centre's light lost at the image's farthest corner (0–0.9). Default 0.
    #[serde(default)]
    pub vignetting_corner: f64,
    /// Fraction of the LED's true light (`led.radiance_dn`) the lens scatters into a halo
    /// around its image (0–0.5). Default 0. No halo when `led.radiance_dn` is 0 (an LED no
    /// brighter than full scale: its halo would be under a grey level).
    #[serde(default)]
    pub bloom_fraction: f64,
    /// Standard deviation of the halo (px). Default 3.
    #[serde(default = "default_bloom_sigma_px")]
    pub bloom_sigma_px: f64,
}

fn default_bloom_sigma_px() -> f64 {
    3.0
}

impl Default for OpticsSpec {
    fn default() -> Self {
        OpticsSpec {
            vignetting_corner: 0.0,
            bloom_fraction: 0.0,
            bloom_sigma_px: default_bloom_sigma_px(),
        }
    }
}

impl OpticsSpec {
    /// Checks every key's range, naming it.
    pub fn validate(&self) -> Result<()> {
        in_range("optics.vignetting_corner", self.vignetting_corner, 0.0, 0.9)?;
        in_range("optics.bloom_fraction", self.bloom_fraction, 0.0, 0.5)?;
        in_range("optics.bloom_sigma_px", self.bloom_sigma_px, 0.3, 50.0)
    }

    /// The relative illumination of each pixel of a `width × height` camera whose focal
    /// lengths are `focal_px` and principal point `principal_px` (row-major, 1 at the
    /// principal point); None when the lens does not vignette.
    pub fn vignetting_map(
        &self,
        width: u32,
        height: u32,
        focal_px: [f64; 2],
        principal_px: [f64; 2],
    ) -> Option<Vec<f32>> {
        if self.vignetting_corner <= 0.0 {
            return None;
        }
        let rho2 = |u: f64, v: f64| {
            ((u - principal_px[0]) / focal_px[0]).powi(2)
                + ((v - principal_px[1]) / focal_px[1]).powi(2)
        };
        let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
        let corner = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
            .iter()
            .map(|&(u, v)| rho2(u, v))
            .fold(0.0, f64::max);
        let a2 = (1.0 / (1.0 - self.vignetting_corner).sqrt() - 1.0) / corner.max(1e-12);
        let mut map = Vec::with_capacity((width * height) as usize);
        for v in 0..height {
            for u in 0..width {
                let x = 1.0 + a2 * rho2(u as f64, v as f64);
                map.push((1.0 / (x * x)) as f32);
            }
        }
        Some(map)
    }

    /// Adds the lens's halo around the LED's image in `rect` (sensor px, `(u, v, w, h)`) to
    /// `on` (the LED-on image; `off` is the LED-off image of the same view). `on_rgb` is the
    /// LED's rendered colour (full scale at 1) and `radiance_dn` its true brightness per unit
    /// of it; nothing changes when it or `bloom_fraction` is 0.
    ///
    /// Each pixel's share of the LED's disc is read off the render (its light over the
    /// full-scale LED's) and the halo spreads that share of the LED's true light. The core
    /// itself stays as rendered (full scale where the disc covers the pixel, graded at its
    /// edge): drawn at the true brightness, every pixel the disc touches would clip, and the
    /// render's 2 × 2 supersampling places that edge only to a quarter pixel (tried: in a
    /// noisy burst at the home pose the LED's centre moved to 0.30 px from its projection).
    pub fn add_bloom(
        &self,
        off: &LinearImage,
        on: &mut LinearImage,
        rect: (u32, u32, u32, u32),
        on_rgb: &[f64; 3],
        radiance_dn: f64,
    ) {
        if radiance_dn <= 0.0 || self.bloom_fraction <= 0.0 {
            return;
        }
        let w = on.width as usize;
        let (u0, v0) = (rect.0 as usize, rect.1 as usize);
        let (u1, v1) = (
            (u0 + rect.2 as usize).min(on.width as usize),
            (v0 + rect.3 as usize).min(on.height as usize),
        );
        // The channel the LED is brightest in measures each pixel's share of its disc.
        let c_ref = (0..3)
            .max_by(|&a, &b| on_rgb[a].total_cmp(&on_rgb[b]))
            .unwrap_or(1);
        let full = 255.0 * on_rgb[c_ref];
        // The LED's true light per pixel of the rect (grey levels, 3 channels), unclipped.
        let mut light = Vec::with_capacity((u1 - u0) * (v1 - v0));
        for v in v0..v1 {
            for u in u0..u1 {
                let i = 3 * (v * w + u);
                let (a, b) = (off.data[i + c_ref] as f64, on.data[i + c_ref] as f64);
                // Below a quarter grey level the two renders differ by rounding, not by the LED.
                if b - a <= 0.25 {
                    continue;
                }
                let share = ((b - a) / (full - a).max(1.0)).min(1.0);
                light.push((u, v, on_rgb.map(|c| share * radiance_dn * c)));
            }
        }
        if light.is_empty() {
            return;
        }
        // The halo: each LED pixel's light, times the fraction scattered, spread as a
        // normalised Gaussian; out to 4 σ.
        let s = self.bloom_sigma_px;
        let reach = (4.0 * s).ceil() as i64;
        let norm = self.bloom_fraction / (2.0 * std::f64::consts::PI * s * s);
        let (bu0, bv0) = (
            (u0 as i64 - reach).max(0) as usize,
            (v0 as i64 - reach).max(0) as usize,
        );
        let (bu1, bv1) = (
            (u1 as i64 + reach).min(on.width as i64) as usize,
            (v1 as i64 + reach).min(on.height as i64) as usize,
        );
        // Pixels sit on whole offsets, so the Gaussian is a product of one table per axis.
        let span = (bu1 - bu0).max(bv1 - bv0);
        let g1: Vec<f64> = (0..span)
            .map(|k| (-((k * k) as f64) / (2.0 * s * s)).exp())
            .collect();
        for v in bv0..bv1 {
            for u in bu0..bu1 {
                let mut acc = [0f64; 3];
                for (x, y, px) in &light {
                    let g = norm * g1[u.abs_diff(*x)] * g1[v.abs_diff(*y)];
                    for (a, p) in acc.iter_mut().zip(px) {
                        *a += g * p;
                    }
                }
                let i = 3 * (v * w + u);
                for (c, a) in acc.iter().enumerate() {
                    on.data[i + c] += *a as f32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: u32, h: u32, level: f32) -> LinearImage {
        LinearImage {
            width: w,
            height: h,
            data: vec![level; (3 * w * h) as usize],
        }
    }

    #[test]
    fn the_corner_gets_what_was_asked_and_the_centre_all() {
        let o = OpticsSpec {
            vignetting_corner: 0.25,
            ..OpticsSpec::default()
        };
        let m = o
            .vignetting_map(640, 480, [800.0, 800.0], [320.0, 240.0])
            .unwrap();
        assert!((m[240 * 640 + 320] - 1.0).abs() < 1e-6);
        // The farthest corner from (320, 240) is (0, 0): 0.75 of the centre.
        assert!((m[0] - 0.75).abs() < 1e-5, "{}", m[0]);
        // Halfway out along u, the cos⁴ law of a field angle scaled by α.
        assert!(m[240 * 640 + 160] > 0.9 && m[240 * 640 + 160] < 0.99);
        assert!(OpticsSpec::default()
            .vignetting_map(640, 480, [800.0, 800.0], [320.0, 240.0])
            .is_none());
    }

    #[test]
    fn the_halo_holds_the_scattered_light_and_the_core_is_as_rendered() {
        // A full-scale LED pixel (on 255 over off 30 in green) at (20, 20) of a dark image.
        let off = flat(41, 41, 30.0);
        let mut on = off.clone();
        let i = 3 * (20 * 41 + 20);
        on.data[i + 1] = 255.0;
        on.data[i + 2] = 255.0;
        on.data[i] = 30.0 + 0.25 * 225.0;
        let o = OpticsSpec {
            bloom_fraction: 0.02,
            bloom_sigma_px: 2.0,
            ..OpticsSpec::default()
        };
        o.add_bloom(&off, &mut on, (18, 18, 5, 5), &[0.25, 1.0, 1.0], 20000.0);
        // The halo, summed over the image, is the scattered 2 % of the LED's 20 000 (green);
        // the core keeps its rendered 255 plus its own share of the halo.
        let core_share = 0.02 / (2.0 * std::f64::consts::PI * 4.0) * 20000.0;
        assert!((on.data[i + 1] as f64 - 255.0 - core_share).abs() < 1e-3);
        let halo: f64 = (0..41 * 41)
            .filter(|&p| p != 20 * 41 + 20)
            .map(|p| (on.data[3 * p + 1] - 30.0) as f64)
            .sum();
        let expect = 0.02 * 20000.0 - core_share;
        assert!((halo - expect).abs() < 0.01 * expect, "{halo} vs {expect}");
        // Symmetric about the LED; red a quarter of green, as the LED's colour.
        let at = |u: usize, v: usize, c: usize| on.data[3 * (v * 41 + u) + c];
        assert_eq!(at(17, 20, 1), at(23, 20, 1));
        assert_eq!(at(20, 16, 1), at(20, 24, 1));
        assert!(((at(17, 20, 0) - 30.0) / (at(17, 20, 1) - 30.0) - 0.25).abs() < 1e-4);
        // No LED light in the image, or no bloom: nothing changes.
        let mut dark = off.clone();
        o.add_bloom(&off, &mut dark, (18, 18, 5, 5), &[0.25, 1.0, 1.0], 20000.0);
        assert_eq!(dark, off);
        let mut none = off.clone();
        none.data[i + 1] = 255.0;
        let before = none.clone();
        OpticsSpec::default().add_bloom(&off, &mut none, (18, 18, 5, 5), &[0.25, 1.0, 1.0], 2e4);
        assert_eq!(none, before);
    }

    #[test]
    fn out_of_range_keys_are_named() {
        let o = OpticsSpec {
            vignetting_corner: 1.5,
            ..OpticsSpec::default()
        };
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("optics.vignetting_corner"), "{e}");
    }
}
