//! A passer-by: someone walking between a camera and the cell during a burst, a large dark
//! shape crossing part of the image.
//!
//! Seen from the rig, a person a metre or two from a camera is a dark blob hundreds of pixels
//! wide that moves tens of pixels a frame (walking at 1.4 m/s, 1.5 m from a lens of 800 px
//! focal length, at 15 FPS: 50 px a frame). It hides whatever is behind it, the LED too, and
//! the light it hides changes from frame to frame, which is what the LED detector's blink test
//! looks at. The twin draws it as a disc of `radius_px` (a soft edge one pixel wide) of the dark
//! radiance `dn`, its centre moving in a straight line at `speed_px_per_frame` and passing a
//! random point of the image at the burst's middle frame. Every camera of an exposure sees the
//! same crossing, shifted along u by the parallax of someone that near (`disparity_px` per
//! camera index).
//!
//! Whether someone crosses is drawn once per exposure, with probability `probability`, from a
//! stream of its own: a scene with `probability = 0` (the default) draws exactly what it drew
//! before passers-by existed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::design::in_range;
use crate::error::Result;

/// `[passer_by]` of a scene: how often someone crosses the cameras' view, and how they look.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PasserBySpec {
    /// Chance that someone crosses the view during an exposure (a burst), 0–1. Default 0.
    #[serde(default)]
    pub probability: f64,
    /// Radius of the dark shape (px). Default 120.
    #[serde(default = "default_radius_px")]
    pub radius_px: f64,
    /// Its speed across the image (px per frame). Default 50.
    #[serde(default = "default_speed_px_per_frame")]
    pub speed_px_per_frame: f64,
    /// Its radiance (grey levels, every channel): dark clothes in the room light. Default 12.
    #[serde(default = "default_dn")]
    pub dn: f64,
    /// How far along u (px) each next camera sees the shape shifted (the parallax of someone
    /// near the rig). Default 150.
    #[serde(default = "default_disparity_px")]
    pub disparity_px: f64,
}

fn default_radius_px() -> f64 {
    120.0
}

fn default_speed_px_per_frame() -> f64 {
    50.0
}

fn default_dn() -> f64 {
    12.0
}

fn default_disparity_px() -> f64 {
    150.0
}

impl Default for PasserBySpec {
    fn default() -> Self {
        PasserBySpec {
            probability: 0.0,
            radius_px: default_radius_px(),
            speed_px_per_frame: default_speed_px_per_frame(),
            dn: default_dn(),
            disparity_px: default_disparity_px(),
        }
    }
}

/// Mixed into an exposure's seed for the passer-by's own stream ("PASSERBY").
const STREAM: u64 = 0x5041_5353_4552_4259;

impl PasserBySpec {
    /// Checks every key's range, naming it.
    pub fn validate(&self) -> Result<()> {
        in_range("passer_by.probability", self.probability, 0.0, 1.0)?;
        in_range("passer_by.radius_px", self.radius_px, 1.0, 5000.0)?;
        in_range(
            "passer_by.speed_px_per_frame",
            self.speed_px_per_frame,
            0.0,
            1000.0,
        )?;
        in_range("passer_by.dn", self.dn, 0.0, 255.0)?;
        in_range("passer_by.disparity_px", self.disparity_px, -2000.0, 2000.0)
    }

    /// The crossing of the exposure whose seed is `exposure_seed`, or none (nobody passes).
    pub fn draw(&self, exposure_seed: u64) -> Option<Crossing> {
        if self.probability <= 0.0 {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(exposure_seed ^ STREAM);
        if rng.random::<f64>() >= self.probability {
            return None;
        }
        Some(Crossing {
            centre_frac: (rng.random::<f64>(), rng.random::<f64>()),
            heading_rad: rng.random_range(0.0..std::f64::consts::TAU),
            shift_u_px: 0.0,
            radius_px: self.radius_px,
            speed_px_per_frame: self.speed_px_per_frame,
            dn: self.dn,
        })
    }
}

/// One crossing of one camera's view during a burst.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Where the shape's centre is at the burst's middle frame, as fractions of the image's
    /// width and height.
    pub centre_frac: (f64, f64),
    /// Its direction of motion (rad, from +u towards +v).
    pub heading_rad: f64,
    /// Shift along u (px) of this camera's view of it (the parallax; 0 for the first camera).
    pub shift_u_px: f64,
    /// Radius (px).
    pub radius_px: f64,
    /// Speed (px per frame).
    pub speed_px_per_frame: f64,
    /// Radiance (grey levels).
    pub dn: f64,
}

impl Crossing {
    /// The shape's centre (px) in frame `k` of a burst of `n` frames, on an image of
    /// `width × height` px.
    pub fn centre_px(&self, k: usize, n: usize, width: usize, height: usize) -> (f64, f64) {
        let t = k as f64 - (n as f64 - 1.0) / 2.0;
        let d = t * self.speed_px_per_frame;
        (
            self.centre_frac.0 * width as f64 + self.shift_u_px + d * self.heading_rad.cos(),
            self.centre_frac.1 * height as f64 + d * self.heading_rad.sin(),
        )
    }

    /// How much (0–1) of pixel (u, v) a shape centred at `centre` (px) covers: the disc with
    /// a linear edge one pixel wide.
    pub fn coverage(&self, centre: (f64, f64), u: usize, v: usize) -> f32 {
        let (du, dv) = (u as f64 - centre.0, v as f64 - centre.1);
        let d = (du * du + dv * dv).sqrt();
        (self.radius_px + 0.5 - d).clamp(0.0, 1.0) as f32
    }

    /// Whether the shape comes within `margin_px` of point `uv` (px) in any frame of a burst
    /// of `n` frames (the margin: the size of what is there, e.g. a cue's image radius).
    pub fn covers_in_burst(
        &self,
        uv: (f64, f64),
        margin_px: f64,
        n: usize,
        width: usize,
        height: usize,
    ) -> bool {
        (0..n).any(|k| {
            let c = self.centre_px(k, n, width, height);
            (uv.0 - c.0).hypot(uv.1 - c.1) <= self.radius_px + 0.5 + margin_px
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nobody_passes_at_probability_zero_and_everyone_at_one() {
        let mut spec = PasserBySpec::default();
        assert!((0..100).all(|s| spec.draw(s).is_none()));
        spec.probability = 1.0;
        assert!((0..100).all(|s| spec.draw(s).is_some()));
        spec.probability = 0.3;
        let n = (0..1000).filter(|&s| spec.draw(s).is_some()).count();
        assert!((240..360).contains(&n), "{n} of 1000");
        // Same seed, same crossing.
        assert_eq!(spec.draw(17), spec.draw(17));
    }

    #[test]
    fn the_shape_moves_at_its_speed_and_covers_its_disc() {
        let spec = PasserBySpec {
            probability: 1.0,
            ..Default::default()
        };
        let c = spec.draw(3).unwrap();
        let (a, b) = (c.centre_px(0, 10, 640, 480), c.centre_px(9, 10, 640, 480));
        assert!(((b.0 - a.0).hypot(b.1 - a.1) - 9.0 * 50.0).abs() < 1e-9);
        let m = c.centre_px(4, 10, 640, 480);
        let at = (m.0.round() as usize, m.1.round() as usize);
        assert_eq!(c.coverage(m, at.0, at.1), 1.0);
        assert_eq!(c.coverage((0.0, 0.0), 200, 0), 0.0);
        assert_eq!(c.coverage((0.0, 0.0), 120, 0), 0.5);
    }
}
