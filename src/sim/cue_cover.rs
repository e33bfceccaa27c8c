//! A cue partly covered: a drop of glue (or a smear of dust) on the fixture's plate that hides
//! part of one white cue, as a real glue cell's fixture has after a few shifts.
//!
//! The twin draws it as a thin disc of `radius_m` and colour `rgb` on the plate, lying over
//! the cue's rim: its centre is on a line through the cue's centre at a random angle in the
//! plate's plane, as far out as hides `depth` of the cue's diameter along that line. It is
//! drawn over the cue (a hair thicker), so the cue's image has a bite out of its edge.
//!
//! Whether a placement of the fixture has one, on which cue and at which angle is drawn from a
//! stream seeded by the scene's seed and the placement itself (the bits of `bf_from_pf`): the
//! same placement always shows the same cover, a moved fixture may show another, and a scene
//! with `probability = 0` (the default) draws what it drew before covers existed. Ground truth:
//! the engine sees only the frames.

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::design::in_range;
use crate::error::Result;

/// `[cue_cover]` of a scene: how often a placement has a cue partly covered, and by what.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CueCoverSpec {
    /// Chance that a placement of the fixture has one cue partly covered, 0–1. Default 0.
    #[serde(default)]
    pub probability: f64,
    /// Radius of the drop (m). Default 0.006.
    #[serde(default = "default_radius_m")]
    pub radius_m: f64,
    /// How much of the cue's diameter it hides along the line through both centres (0–0.6).
    /// Default 0.25.
    #[serde(default = "default_depth")]
    pub depth: f64,
    /// Its colour (linear RGB reflectance): dried glue, amber. Default [0.40, 0.33, 0.18].
    #[serde(default = "default_rgb")]
    pub rgb: [f64; 3],
}

fn default_radius_m() -> f64 {
    0.006
}

fn default_depth() -> f64 {
    0.25
}

fn default_rgb() -> [f64; 3] {
    [0.40, 0.33, 0.18]
}

impl Default for CueCoverSpec {
    fn default() -> Self {
        CueCoverSpec {
            probability: 0.0,
            radius_m: default_radius_m(),
            depth: default_depth(),
            rgb: default_rgb(),
        }
    }
}

/// Mixed into the placement's seed for the cover's own stream ("CUECOVER").
const COVER_STREAM: u64 = 0x4355_4543_4f56_4552;

/// One placement's cover. Ground truth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CueCover {
    /// Which cue (index into the scene's `cues_pf_m`).
    pub cue: usize,
    /// The drop's centre in PF (m), on the cue plane (PF y = 0).
    pub centre_pf_m: Vector3<f64>,
    /// The drop's radius (m).
    pub radius_m: f64,
}

impl CueCoverSpec {
    /// Checks the keys; the error names the one out of range.
    pub fn validate(&self) -> Result<()> {
        in_range("cue_cover.probability", self.probability, 0.0, 1.0)?;
        in_range("cue_cover.radius_m", self.radius_m, 0.0005, 0.05)?;
        in_range("cue_cover.depth", self.depth, 0.0, 0.6)?;
        for c in self.rgb {
            in_range("cue_cover.rgb", c, 0.0, 1.0)?;
        }
        Ok(())
    }

    /// The cover of the fixture placed at `bf_from_pf` (None: its cues are clean), for cues
    /// printed at `cues_pf` (m) of radius `cue_radius_m`, from the scene's `seed`.
    pub fn draw(
        &self,
        seed: u64,
        bf_from_pf: &Isometry3<f64>,
        cues_pf: &[Vector3<f64>],
        cue_radius_m: f64,
    ) -> Option<CueCover> {
        if self.probability <= 0.0 {
            return None;
        }
        // The placement's bits, folded into one seed (FNV-1a over the eight numbers).
        let t = bf_from_pf.translation.vector;
        let q = bf_from_pf.rotation.coords;
        let mut h = 0xcbf2_9ce4_8422_2325u64 ^ seed ^ COVER_STREAM;
        for x in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
            h = (h ^ x.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(h);
        if !rng.random_bool(self.probability) {
            return None;
        }
        let cue = rng.random_range(0..cues_pf.len());
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        // Its rim reaches `depth · 2 r` into the cue along the line through both centres.
        let out = cue_radius_m + self.radius_m - self.depth * 2.0 * cue_radius_m;
        let dir = Vector3::new(angle.cos(), 0.0, angle.sin());
        Some(CueCover {
            cue,
            centre_pf_m: cues_pf[cue] + out * dir,
            radius_m: self.radius_m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cues() -> [Vector3<f64>; 3] {
        [
            Vector3::zeros(),
            Vector3::new(0.3, 0.0, 0.0),
            Vector3::new(0.08, 0.0, 0.17),
        ]
    }

    #[test]
    fn the_drop_hides_the_asked_share_of_the_cues_diameter() {
        let spec = CueCoverSpec {
            probability: 1.0,
            ..Default::default()
        };
        let c = spec
            .draw(7, &Isometry3::translation(0.5, 0.0, 0.2), &cues(), 0.010)
            .unwrap();
        let d = (c.centre_pf_m - cues()[c.cue]).norm();
        // The drop's rim reaches 0.25 of the cue's 20 mm diameter, 5 mm, inside the cue's rim.
        assert!((0.010 - (d - c.radius_m) - 0.005).abs() < 1e-12, "{d}");
        assert_eq!(c.centre_pf_m.y, 0.0);
    }

    #[test]
    fn same_placement_same_cover_and_none_when_off() {
        let spec = CueCoverSpec {
            probability: 0.5,
            ..Default::default()
        };
        let p = Isometry3::translation(0.5, 0.01, 0.2);
        assert_eq!(
            spec.draw(1, &p, &cues(), 0.01),
            spec.draw(1, &p, &cues(), 0.01)
        );
        let covered = (0..400)
            .filter(|i| {
                let p = Isometry3::translation(0.5 + *i as f64 * 1e-4, 0.0, 0.2);
                spec.draw(1, &p, &cues(), 0.01).is_some()
            })
            .count();
        assert!((160..240).contains(&covered), "{covered} of 400");
        let off = CueCoverSpec::default();
        assert_eq!(off.draw(1, &p, &cues(), 0.01), None);
    }

    #[test]
    fn bad_keys_are_named() {
        let spec = CueCoverSpec {
            depth: 0.9,
            ..Default::default()
        };
        assert!(spec
            .validate()
            .unwrap_err()
            .to_string()
            .contains("cue_cover.depth"));
    }
}
