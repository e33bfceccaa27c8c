//! GROUND TRUTH of the twin, for studies and tests only: where the tip and fixture really
//! are, the true camera models, and the operator moving the fixture.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::super::cell_render::CellTruth;
use super::super::physics::{cell_obstacles, settle_fixture};
use super::TwinWorld;
use crate::error::Result;
use crate::robot::Joints;

impl TwinWorld {
    /// GROUND TRUTH: the true state were the arm at commanded joints `q` (no repeatability
    /// draw: the arm's systematic error only).
    pub fn truth_at(&self, q: &Joints) -> Result<CellTruth> {
        self.cell
            .truth(q, &self.bf_from_pf, None::<&mut ChaCha8Rng>)
    }

    /// The operator moves the fixture by (dx, dy) m and `dyaw_deg` about its origin; it settles.
    pub fn move_fixture(&mut self, dx_m: f64, dy_m: f64, dyaw_deg: f64) -> Result<()> {
        let o = Point3::from(self.bf_from_pf.translation.vector);
        let moved = Isometry3::translation(dx_m, dy_m, 0.0)
            * Isometry3::rotation_wrt_point(
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), dyaw_deg.to_radians()),
                o,
            )
            * self.bf_from_pf;
        self.bf_from_pf = settle_fixture(&self.cell.scene, &moved, 0.005)?.bf_from_pf;
        self.dynamics.set_obstacles(&cell_obstacles(
            &self.cell.scene,
            &self.part,
            &self.bf_from_pf,
        ));
        self.epoch = None;
        let q_servo = self.dynamics.joints();
        self.truth =
            self.cell
                .truth_servo(&self.q, &q_servo, &self.bf_from_pf, Some(&mut self.rng))?;
        Ok(())
    }

    /// How many times the arm or its tool touched the cell so far (ground truth: a touch
    /// stops the arm with [`crate::Error::Collision`]; 0 when every move was clear).
    pub fn collisions(&self) -> usize {
        self.dynamics.collisions()
    }

    /// GROUND TRUTH (studies and tests only; never the engine): the true state now.
    pub fn truth(&self) -> &CellTruth {
        &self.truth
    }

    /// GROUND TRUTH: the height (m) of a point (BF) above the part's surface at the TRUE
    /// fixture pose (its distance to the surface).
    pub fn height_above_part(&self, p_bf: &Vector3<f64>) -> f64 {
        let p_pf = (self.bf_from_pf.inverse() * Point3::from(*p_bf)).coords;
        self.part.closest(&p_pf).0
    }

    /// GROUND TRUTH: where camera `cam` sees the lit LED's mirror images now (on the plate and
    /// the part; none when nothing is glossy), brightest first.
    pub fn led_mirror_images(&self, cam: usize) -> Result<Vec<crate::sim::MirrorImage>> {
        self.camera(cam)?;
        self.cell.led_mirror_images(cam, &self.truth)
    }

    /// GROUND TRUTH: the random draws of camera `cam`'s latest burst (its blink phase,
    /// vibration phases, drift and noise seed), or None if it has not captured since the
    /// last move: with the truth, where a perfect detector would have found what it saw.
    pub fn last_burst_draw(&self, cam: usize) -> Option<crate::sim::BurstDraw> {
        let e = self.epoch.as_ref()?;
        if !e.used.get(cam).copied().unwrap_or(false) {
            return None;
        }
        Some(self.camera_draw(&e.draw, cam))
    }

    /// GROUND TRUTH: the TRUE camera models.
    pub fn true_camera_models(&self) -> Vec<crate::camera::Cahvor> {
        self.cell.cameras.iter().map(|c| c.true_model).collect()
    }
}
