//! Teach (paper section III-D, Algorithm 1): each target approached from a standoff by
//! steps of a fraction α of the remaining distance, the LED observed after every step, the
//! model refined near the target and the fixture re-estimated, until the reported tip is
//! within ε of the target's current estimate.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Vector3};

use super::aim::in_configuration;
use super::cell::Cell;
use super::config::{LocalModel, AFFINE_RIDGE_M};
use super::fixture_estimate::estimate_fixture;
use super::local_model::{fit_local_affine, mean_shift, rigid_shift_at, NearSample};
use super::program::{ProgramCamera, SkippedTarget, TaughtProgram, TaughtTarget, PROGRAM_VERSION};
use super::samples::{refit_camera, SampleStage};
use super::target::Target;
use super::Engine;
use crate::error::{Error, Result};
use crate::robot::{linear_path, Joints, LinearPathOptions};

impl Engine {
    /// The tool pose in PF the engine will aim for at `target`: the target's axis, and its
    /// spin or, left open, the spin that puts the LED toward the cameras, turned by `extra_spin`.
    pub(super) fn pf_from_tool(
        &self,
        target: &Target,
        extra_spin_rad: f64,
    ) -> Result<Isometry3<f64>> {
        let f = self.fixture_or_err()?;
        if let Some(spin) = target.spin_deg {
            let mut t = target.clone();
            t.spin_deg = Some(spin + extra_spin_rad.to_degrees());
            return Ok(t.pf_from_tool(&Vector3::x()));
        }
        let at_bf = f.bf_from_pf * Point3::from(target.position_pf());
        let z_bf = f.bf_from_pf.rotation * Vector3::from(target.tool_z_pf);
        let rot_bf = self.facing_rotation(&at_bf.coords, &z_bf, extra_spin_rad);
        let x_pf = f.bf_from_pf.rotation.inverse() * (rot_bf * Vector3::x());
        Ok(target.pf_from_tool(&x_pf))
    }

    /// Where the tip must go for `pf_from_tool` under the current fixture estimate (BF): the
    /// paper's `x_t^R = H_p x_i^P` and `q_r^R`, the fixture's rotation composed with the
    /// target's.
    pub fn goal_bf(&self, pf_from_tool: &Isometry3<f64>) -> Result<Isometry3<f64>> {
        let mut g = self.fixture_or_err()?.bf_from_pf * pf_from_tool;
        let at = g.translation.vector;
        g.translation.vector +=
            self.local_shift_bf + self.local_gradient * (at - self.local_focus_bf);
        Ok(g)
    }

    /// The local part of the model (`LocalModel::RigidShift`): the weighted mean, over the
    /// samples two or more cameras saw (each triangulated from the cameras that saw it and did
    /// not flag it an outlier), of the reported LED minus the LED triangulated with the
    /// current models, weights `exp(−(d/r)²)` around `focus_bf`. Zero with no sample near.
    pub(super) fn update_local_shift(&mut self, focus_bf: &Vector3<f64>) {
        self.local_shift_bf = mean_shift(
            &self.near_samples(0, focus_bf),
            self.config.local_shift_prior_weight,
        );
        self.local_gradient = Matrix3::zeros();
        self.local_focus_bf = *focus_bf;
    }

    /// [`LocalModel::LocalAffine`]: the shift and its gradient near `focus_bf`
    /// ([`fit_local_affine`]); the rigid shift where the fit is singular.
    pub(super) fn update_local_affine(&mut self, focus_bf: &Vector3<f64>) {
        match fit_local_affine(&self.near_samples(0, focus_bf), focus_bf, AFFINE_RIDGE_M) {
            Some((shift, gradient)) => {
                self.local_shift_bf = shift;
                self.local_gradient = gradient;
                self.local_focus_bf = *focus_bf;
            }
            None => self.update_local_shift(focus_bf),
        }
    }

    /// A tool with several LEDs: the local shift at the tip of `goal_bf` (BF, m), from each
    /// LED's own shift near its place at the goal ([`mean_shift`]) as a small rigid motion
    /// of the tool ([`rigid_shift_at`]): the arm's orientation error is seen in how the LEDs'
    /// shifts differ, instead of assumed away. An LED with no sample near is left out; with
    /// none near at all the shift is zero.
    pub(super) fn update_tool_shift(&mut self, goal_bf: &Isometry3<f64>) {
        let shifts: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .leds_from_tip(goal_bf)
            .iter()
            .enumerate()
            .filter_map(|(k, p)| {
                let near = self.near_samples(k, p);
                (!near.is_empty())
                    .then(|| (*p, mean_shift(&near, self.config.local_shift_prior_weight)))
            })
            .collect();
        let tip = goal_bf.translation.vector;
        self.local_shift_bf = rigid_shift_at(&shifts, &tip, self.config.tool_rotation_ridge_m2);
        self.local_gradient = Matrix3::zeros();
        self.local_focus_bf = tip;
    }

    /// The samples of the tool's LED `led` near `focus_bf` that two or more cameras saw:
    /// each with its weight `exp(−(d/r)²)` (`r = near_radius_m`, none below 1e-3), the LED as
    /// the robot reported it and as the current models triangulate it from the cameras that
    /// did not flag it an outlier (BF, m).
    fn near_samples(&mut self, led: usize, focus_bf: &Vector3<f64>) -> Vec<NearSample> {
        let r = self.config.near_radius_m;
        let mut out = Vec::new();
        for (k, s) in self
            .samples
            .iter()
            .enumerate()
            .filter(|(_, s)| s.led == led)
        {
            let w = (-((s.led_bf_m - focus_bf).norm() / r).powi(2)).exp();
            if w < 1e-3 {
                continue;
            }
            if let Some(seen_bf_m) = self.triangulated.seen_bf_m(&self.models, k, s) {
                out.push(NearSample {
                    weight: w,
                    reported_bf_m: s.led_bf_m,
                    seen_bf_m,
                });
            }
        }
        out
    }

    /// The current local shift of the model (BF, m): see [`LocalModel::RigidShift`].
    pub fn local_shift_bf(&self) -> Vector3<f64> {
        self.local_shift_bf
    }

    /// Plans a target's approach: a spin (the preferred one, else turned in 30° steps) for
    /// which the approach start and the goal are reachable, the straight approach between them
    /// is feasible, and the LED is predicted inside every image at both ends. Returns the PF
    /// tool pose and the joints at the approach start.
    pub(super) fn plan_target(
        &self,
        cell: &mut dyn Cell,
        target: &Target,
    ) -> Result<(Isometry3<f64>, Joints)> {
        let q0 = cell.joints()?;
        let mut last = String::from("no spin tried");
        for k in [
            0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 120.0, -120.0, 180.0f64,
        ] {
            let pf_from_tool = self.pf_from_tool(target, k.to_radians())?;
            let goal = self.goal_bf(&pf_from_tool)?;
            let start = goal * Translation3::new(0.0, 0.0, -self.config.approach_standoff_m);
            let leds_in_view =
                |tip: &Isometry3<f64>| self.leds_from_tip(tip).iter().all(|p| self.in_view(p));
            if !leds_in_view(&goal) || !leds_in_view(&start) {
                last = format!("spin {k:+.0}°: the LED would leave a camera's view");
                continue;
            }
            if (goal.translation.z - self.setup.floor_z_bf_m) < 0.0 {
                last = "the target is below the floor".into();
                continue;
            }
            let arm = cell.arm();
            let q_start = match arm.inverse(&start, &self.setup.tip_frame, Some(&q0)) {
                Ok(sols) => match in_configuration(arm, &sols, &self.setup.clear_joints) {
                    Some(q) => q,
                    None => {
                        last = format!(
                            "spin {k:+.0}°: approach start reachable only in another arm configuration"
                        );
                        continue;
                    }
                },
                Err(e) => {
                    last = format!("spin {k:+.0}°: approach start unreachable: {e}");
                    continue;
                }
            };
            let approach = match linear_path(
                arm,
                &q_start,
                &goal,
                &self.setup.tip_frame,
                &LinearPathOptions::default(),
            ) {
                Ok(samples) => samples,
                Err(e) => {
                    last = format!("spin {k:+.0}°: {e}");
                    continue;
                }
            };
            // The approach's swept path, from its start to the target, must be clear.
            let mut swept = vec![q_start];
            swept.extend(approach);
            if let Err(e) = self.clearance.along(arm, &swept, "the approach") {
                last = format!("spin {k:+.0}°: {e}");
                continue;
            }
            return Ok((pf_from_tool, q_start));
        }
        Err(Error::TargetFailed {
            target: target.id.clone(),
            reason: format!("unreachable with the LED in view ({last})"),
        })
    }

    /// Refines the model around the target, the tip's goal `goal_bf` (BF, m), as
    /// `local_model` says: with `RigidShift` only the local part (the preplan's CAHVOR models
    /// stay as fitted); with `WeightedRefit` every camera's CAHVOR model, weighted toward the
    /// (first) LED's place at the goal — a camera whose fit fails keeps its previous model and
    /// the failure is noted; with `None` nothing. A tool with several LEDs has its local part
    /// from every LED's shift at once ([`Engine::update_tool_shift`]), with either local
    /// model.
    pub(super) fn refine_locally(&mut self, goal_bf: &Isometry3<f64>) {
        let focus_bf = &self.led_from_tip(goal_bf);
        match self.config.local_model {
            LocalModel::None => {}
            LocalModel::RigidShift | LocalModel::LocalAffine if self.setup.leds.len() > 1 => {
                self.update_tool_shift(goal_bf)
            }
            LocalModel::RigidShift => self.update_local_shift(focus_bf),
            LocalModel::LocalAffine => self.update_local_affine(focus_bf),
            LocalModel::WeightedRefit => {
                let mut worst_rms: f64 = 0.0;
                for cam in 0..self.models.len() {
                    let mut m = self.models[cam];
                    match refit_camera(
                        &mut self.samples,
                        cam,
                        &mut m,
                        Some(focus_bf),
                        self.config.near_weight,
                        self.config.near_radius_m,
                        self.config.camera_no_skew,
                    ) {
                        Ok(report) => {
                            self.models[cam] = m;
                            worst_rms = worst_rms.max(report.rms_px);
                        }
                        Err(e) => {
                            let note = format!(
                                "refit of camera {} failed ({e}); the previous model is kept",
                                self.setup.cameras[cam].name
                            );
                            self.say(&note);
                            self.notes.push(note);
                        }
                    }
                }
                if worst_rms > 0.0 {
                    self.fitted_gate(worst_rms);
                }
            }
        }
    }

    /// Algorithm 1's `H_p ← estimate3DPose(P_C^U, Γ_C)` with the current models; a failure
    /// keeps the previous estimate and is noted.
    pub(super) fn reestimate_fixture(&mut self, target_id: &str) {
        let Some(cues) = self.fixture.as_ref().map(|f| f.cues_uv_px.clone()) else {
            return;
        };
        match estimate_fixture(&self.models, &self.setup, &cues, self.config.level_fixture) {
            Ok(f) => self.set_fixture(f),
            Err(e) => {
                let note = format!("target {target_id}: fixture re-estimate failed ({e}); kept");
                self.notes.push(note);
            }
        }
    }

    /// Teach (Algorithm 1) for one target: from the approach start, move a fraction α of the
    /// remaining distance toward the current estimate of the target, observe the LED, add the
    /// sample, refit the models (weighted toward the target), re-estimate the fixture and the
    /// target, until the reported tip is within ε. Returns the taught pose.
    pub fn teach_target(&mut self, cell: &mut dyn Cell, target: &Target) -> Result<TaughtTarget> {
        self.guarded(cell, |e, cell| e.teach_target_unguarded(cell, target))
    }

    /// [`Engine::teach_target`] without the stop guard, for the stages that call it.
    pub(super) fn teach_target_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        target: &Target,
    ) -> Result<TaughtTarget> {
        target.validate()?;
        cell.stage_started(&SampleStage::Teach {
            target: target.id.clone(),
        });
        if self.config.redetect_each_target {
            self.detect_quietly(cell)?;
        }
        // The last target's gradient does not hold here: the plan takes its shift alone.
        self.local_gradient = Matrix3::zeros();
        let (pf_from_tool, q_start) = self.plan_target(cell, target)?;
        // The local part of the model at this target, from the samples already near it.
        if matches!(
            self.config.local_model,
            LocalModel::RigidShift | LocalModel::LocalAffine
        ) {
            let at = self.fixture_or_err()?.bf_from_pf * pf_from_tool;
            self.refine_locally(&at);
        }
        self.move_joints_checked(
            cell,
            &q_start,
            &format!("the move to target {}'s approach start", target.id),
        )?;
        let tip = self.setup.tip_frame.clone();
        let mut x_r = cell.reported_pose(&tip)?.translation.vector;
        let mut steps = 0;
        let mut misses = 0;
        let mut dwelled = self.config.dwell_observations == 0;
        let stage = SampleStage::Teach {
            target: target.id.clone(),
        };
        let result = loop {
            let goal = self.goal_bf(&pf_from_tool)?;
            let x_t = goal.translation.vector;
            let d = (x_r - x_t).norm();
            if d <= self.config.epsilon_m && steps > 0 {
                if dwelled {
                    break Ok(d);
                }
                // Dwell: more samples at the reached pose, then the target is looked at again.
                dwelled = true;
                let leds_bf = self.reported_leds(cell)?;
                for _ in 0..self.config.dwell_observations {
                    let samples = self.observe_tool(cell, &leds_bf, &stage)?;
                    self.samples.extend(samples);
                }
                self.refine_locally(&goal);
                self.reestimate_fixture(&target.id);
                continue;
            }
            if steps == self.config.max_steps {
                break Err(Error::TargetFailed {
                    target: target.id.clone(),
                    reason: format!(
                        "not reached in {} steps: still {:.3} mm from the estimate (ε = {:.3} mm)",
                        steps,
                        d * 1e3,
                        self.config.epsilon_m * 1e3
                    ),
                });
            }
            let alpha = if (1.0 - self.config.alpha) * d < self.config.epsilon_m {
                1.0
            } else {
                self.config.alpha
            };
            let x_m = x_r + alpha * (x_t - x_r);
            let pose = Isometry3::from_parts(Translation3::from(x_m), goal.rotation);
            // A step that is not clear is not sent: the target is given up and the arm
            // backs out; any other error ends the teach at once.
            match self.move_linear_checked(
                cell,
                &pose,
                &format!("target {}: approach step {}", target.id, steps + 1),
            ) {
                Err(e @ Error::MoveNotClear { .. }) => break Err(e),
                other => other?,
            }
            steps += 1;
            x_r = cell.reported_pose(&tip)?.translation.vector;
            let leds_bf = self.reported_leds(cell)?;
            let samples = self.observe_tool(cell, &leds_bf, &stage)?;
            // A step is a miss when fewer than two cameras saw the LED (it cannot be
            // triangulated; with several LEDs, when none was); with more cameras, one that
            // missed it leaves the others' sample.
            if samples.iter().all(|s| s.uv_px.iter().flatten().count() < 2) {
                misses += 1;
                let note = format!(
                    "target {}: step {steps}: the LED was not seen by two cameras",
                    target.id
                );
                self.say(&note);
                self.notes.push(note);
                if misses > self.config.max_led_misses {
                    break Err(Error::TargetFailed {
                        target: target.id.clone(),
                        reason: format!("the LED was not seen at {misses} steps (occluded?)"),
                    });
                }
            }
            self.samples.extend(samples);
            self.refine_locally(&goal);
            self.reestimate_fixture(&target.id);
        };
        let q = cell.joints()?;
        let reached = cell.reported_pose(&tip)?;
        // Back out along the tool axis, clear of the part, whatever happened.
        let back = reached * Translation3::new(0.0, 0.0, -self.config.approach_standoff_m);
        self.move_linear_checked(
            cell,
            &back,
            &format!("the back-off from target {}", target.id),
        )?;
        let d = result?;
        Ok(TaughtTarget {
            id: target.id.clone(),
            bf_from_tool: reached,
            pf_from_tool,
            joints_rad: q,
            steps,
            final_distance_m: d,
            led_misses: misses,
            motion: target.motion,
        })
    }

    /// Teach (paper section III-D) every target in order; a target that fails is skipped with
    /// its reason (the program says which). Needs preplan and detection first.
    pub fn teach(&mut self, cell: &mut dyn Cell, targets: &[Target]) -> Result<TaughtProgram> {
        self.guarded(cell, |e, cell| e.teach_unguarded(cell, targets))
    }

    /// [`Engine::teach`] without the stop guard, for the stages that call it.
    pub(super) fn teach_unguarded(
        &mut self,
        cell: &mut dyn Cell,
        targets: &[Target],
    ) -> Result<TaughtProgram> {
        self.fixture_or_err()?;
        let mut taught = Vec::new();
        let mut skipped = Vec::new();
        for (k, t) in targets.iter().enumerate() {
            match self.teach_target_unguarded(cell, t) {
                Ok(tt) => {
                    self.say(&format!(
                        "teach: target {} ({}/{}) reached in {} steps",
                        t.id,
                        k + 1,
                        targets.len(),
                        tt.steps
                    ));
                    taught.push(tt);
                }
                Err(
                    e @ (Error::TargetFailed { .. }
                    | Error::Unreachable(_)
                    | Error::OutOfLimits { .. }
                    | Error::MoveNotClear { .. }),
                ) => {
                    self.say(&format!("teach: target {} skipped: {e}", t.id));
                    skipped.push(SkippedTarget {
                        id: t.id.clone(),
                        reason: e.to_string(),
                    });
                }
                Err(e) => return Err(e),
            }
        }
        // The final models and fixture describe the program; re-estimate once with them.
        let cues = self.fixture_or_err()?.cues_uv_px.clone();
        let fixture =
            estimate_fixture(&self.models, &self.setup, &cues, self.config.level_fixture)?;
        Ok(TaughtProgram {
            version: PROGRAM_VERSION,
            tip_frame: self.setup.tip_frame.clone(),
            targets: taught,
            skipped,
            cameras: self
                .setup
                .cameras
                .iter()
                .zip(&self.models)
                .map(|(c, m)| ProgramCamera {
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                    model: *m,
                })
                .collect(),
            fixture,
            samples: self.samples.clone(),
        })
    }
}
