//! Preplan (paper section III-B): the LED swept over a grid of poses above the fixture that
//! every camera sees, and each camera's CAHVOR model fitted to the robot's reported LED
//! positions and their images.

use nalgebra::{Isometry3, Point3, Translation3, Vector2, Vector3};
use serde::Serialize;

use super::aim::in_configuration;
use super::cell::Cell;
use super::samples::{mean_sample, refit_camera, Sample, SampleStage, MIN_FIT_SAMPLES};
use super::Engine;
use crate::camera::{fit_cahvor, initial_cahvor_from_nominal, Cahvor, FitOptions, Observation};
use crate::error::{Error, Result};
use crate::robot::Joints;

/// The preplan keeps the tool this far outside the part's box (m): the rough fixture
/// estimate is good to a few centimetres and degrees.
pub const KEEP_OUT_MARGIN_M: f64 = 0.05;

/// Spacing of the low LED visits around each cue (m).
const CUE_VISIT_SPREAD_M: f64 = 0.025;
/// No point of the tool comes closer than this to the cue plane on a low visit (m).
const CUE_VISIT_CLEARANCE_M: f64 = 0.012;

/// What the preplan did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PreplanReport {
    /// Poses planned (reachable, LED predicted in every image).
    pub poses_planned: usize,
    /// Grid poses left out because the arm there, or on every move to there that was
    /// tried, would not keep its clearance from the cell (its obstacles, the fixture and the
    /// part as roughly located).
    pub poses_not_clear: usize,
    /// Poses at which every camera saw the LED.
    pub samples_seen: usize,
    /// Per camera: RMS residual of the equally weighted CAHVOR fit (px).
    pub rms_px: Vec<f64>,
}

impl Engine {
    /// Preplan (paper section III-B): finds roughly where the cues are with the nominal
    /// models, sweeps the LED over a grid of poses above them that both cameras see, and fits
    /// each camera's CAHVOR model to the samples (nominal K and a pose fit to start, then the
    /// full model, equal weights).
    pub fn preplan(&mut self, cell: &mut dyn Cell) -> Result<PreplanReport> {
        self.guarded(cell, |e, cell| e.preplan_unguarded(cell))
    }

    /// [`Engine::preplan`] without the stop guard, for the stages that call it.
    pub(super) fn preplan_unguarded(&mut self, cell: &mut dyn Cell) -> Result<PreplanReport> {
        cell.stage_started(&SampleStage::Preplan);
        self.say("preplan: locating the cues with the nominal camera models");
        self.clear_view(cell)?;
        // The cues' centroid: each camera's ray through the centroid of its three strongest
        // detections (no correspondence needed), met with the floor plane. Stereo depth from
        // the nominal models would be off by decimetres (a 1° error is ~14 px of disparity);
        // a ray on a known plane is off by centimetres.
        let mut sum = Vector3::zeros();
        for cam in 0..self.models.len() {
            let d = self.observe_every_cue(cell, cam)?;
            let c = &self.setup.cameras[cam];
            let want = self.setup.cues_pf_m.len();
            if d.len() < want {
                return Err(Error::CuesNotFound(format!(
                    "preplan: camera {} ({}) sees {} of the {want} cues (best of {} bursts); the fixture must be in view",
                    cam,
                    c.name,
                    d.len(),
                    super::CUE_TRIES
                )));
            }
            let mean_uv = d[..want].iter().sum::<Vector2<f64>>() / want as f64;
            let ray = Cahvor::from(c.nominal.to_cahv()).unproject(&mean_uv);
            let t = (self.setup.floor_z_bf_m - ray.origin.z) / ray.direction.z;
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::Triangulation(format!(
                    "preplan: camera {} ({}) does not look down at the floor (z = {} m)",
                    cam, c.name, self.setup.floor_z_bf_m
                )));
            }
            sum += ray.origin + t * ray.direction;
        }
        let centre = sum / self.models.len() as f64;
        let rough = self.rough_bf_from_pf(&centre);
        self.clearance.place_fixture(&rough, true);
        let (plan, mut not_clear) = self.plan_preplan(cell, &centre)?;
        self.say(&format!(
            "preplan: {} LED poses planned around ({:.3}, {:.3}, {:.3}) m",
            plan.len(),
            centre.x,
            centre.y,
            centre.z
        ));
        let mut seen = 0;
        for (k, q) in plan.iter().enumerate() {
            // A pose no clear move reaches is left out (nothing was sent): the others sample
            // the volume.
            match self.move_joints_checked(cell, q, &format!("preplan pose {}", k + 1)) {
                Err(e @ Error::MoveNotClear { .. }) => {
                    not_clear += 1;
                    let note = format!("preplan: pose {} left out: {e}", k + 1);
                    self.say(&note);
                    self.notes.push(note);
                    continue;
                }
                other => other?,
            }
            let leds = self.reported_leds(cell)?;
            // Each LED's sample is the mean of its observations at this pose.
            let mut per_led: Vec<Vec<Sample>> = vec![Vec::new(); leds.len()];
            for _ in 0..self.config.preplan_observations {
                for s in self.observe_tool(cell, &leds, &SampleStage::Preplan)? {
                    if let Some(v) = per_led.get_mut(s.led) {
                        v.push(s);
                    }
                }
            }
            let samples: Vec<Sample> = per_led.iter().filter_map(|v| mean_sample(v)).collect();
            if samples
                .first()
                .is_some_and(|s| s.uv_px.iter().all(Option::is_some))
            {
                seen += 1;
            }
            self.samples.extend(samples);
            if (k + 1) % 10 == 0 || k + 1 == plan.len() {
                self.say(&format!("preplan: {}/{} poses observed", k + 1, plan.len()));
            }
        }
        let mut rms = Vec::new();
        for cam in 0..self.models.len() {
            let obs: Vec<Observation> = self
                .samples
                .iter()
                .filter_map(|s| Some(Observation::new(s.led_bf_m, (*s.uv_px.get(cam)?)?)))
                .collect();
            if obs.len() < MIN_FIT_SAMPLES {
                let c = &self.setup.cameras[cam];
                return Err(Error::LedNotFound(format!(
                    "preplan: camera {cam} ({}) saw the LED within {:.0} px of where its nominal \
                     model puts it at {} of {} poses (a fit needs {MIN_FIT_SAMPLES}); {} other \
                     blinking lights were refused: check the camera's nominal pose, and that it \
                     sees this robot's LED",
                    c.name,
                    super::NOMINAL_GATE_PX,
                    obs.len(),
                    plan.len(),
                    self.vision.led_candidates_rejected
                )));
            }
            let c = self.setup.cameras[cam].clone();
            // Errors name the camera.
            let name = |e: Error| match e {
                Error::FitDiverged { what, reason } => Error::FitDiverged {
                    what,
                    reason: format!("camera {} ({}): {reason}", cam, c.name),
                },
                other => other,
            };
            let start =
                initial_cahvor_from_nominal(&c.nominal.k, &obs, Some(c.nominal.camera_from_world))
                    .map_err(name)?;
            let options = FitOptions {
                no_skew: self.config.camera_no_skew,
                ..FitOptions::default()
            };
            let fit = fit_cahvor(&obs, &start, &options).map_err(name)?;
            self.models[cam] = fit.model;
            let report = refit_camera(
                &mut self.samples,
                cam,
                &mut self.models[cam],
                None,
                0.0,
                1.0,
                self.config.camera_no_skew,
            )
            .map_err(name)?;
            rms.push(report.rms_px);
            self.say(&format!(
                "preplan: camera {} fitted to {} samples, RMS {:.3} px{}",
                c.name,
                report.samples,
                report.rms_px,
                if report.new_outliers > 0 {
                    format!(", {} outliers left out", report.new_outliers)
                } else {
                    String::new()
                }
            ));
        }
        self.fitted_gate(rms.iter().copied().fold(0.0, f64::max));
        Ok(PreplanReport {
            poses_planned: plan.len(),
            poses_not_clear: not_clear,
            samples_seen: seen,
            rms_px: rms,
        })
    }

    /// The preplan's joint targets: a grid of LED positions in a box above `centre_bf` (the
    /// cues' rough centroid), tool pointing down with the LED toward the cameras, kept where
    /// the arm reaches it within its limits, the tip stays `preplan_clearance_m` above the cue
    /// plane, the arm stays in the configuration of `clear_joints`, the tool stays out of the part's box (placed by the fixture's nominal
    /// orientation at the rough centroid, grown by [`KEEP_OUT_MARGIN_M`]) and the LED is
    /// predicted inside every image; ordered as a serpentine.
    fn plan_preplan(
        &self,
        cell: &mut dyn Cell,
        centre_bf: &Vector3<f64>,
    ) -> Result<(Vec<Joints>, usize)> {
        let [nx, ny, nz] = self.config.preplan_grid;
        let [sx, sy, sz] = self.config.preplan_size_m;
        let r0 = self.preplan_rotation(centre_bf);
        let led_above_tip = (r0 * self.tip_from_led().translation.vector).z;
        let z0 = centre_bf.z + self.config.preplan_clearance_m + led_above_tip.max(0.0);
        let cues = &self.setup.cues_pf_m;
        let rough_bf_from_pf = self.rough_bf_from_pf(centre_bf);
        let keep_out = self.setup.part_bounds_pf_m.map(|[lo, hi]| {
            let m = KEEP_OUT_MARGIN_M;
            (
                Vector3::new(lo[0] - m, lo[1] - m, lo[2] - m),
                Vector3::new(hi[0] + m, hi[1] + m, hi[2] + m),
            )
        });
        let hits_part = |tip_pose: &Isometry3<f64>| {
            let Some((lo, hi)) = keep_out else {
                return false;
            };
            // The tool from the tip back to the flange (0.2 m covers the URDF's tool).
            (0..=8).any(|k| {
                let p = tip_pose * Point3::new(0.0, 0.0, -0.025 * k as f64);
                let q = rough_bf_from_pf.inverse() * p;
                (0..3).all(|a| q[a] >= lo[a] && q[a] <= hi[a])
            })
        };
        // The IK seed is the setup's clear pose, not the reported joints: the plan must not
        // depend on the last digits a controller reports (a seed 3e-16 rad off flipped the
        // wrist's choice at an equidistant pair and lost two poses).
        let mut q = self.setup.clear_joints;
        let mut out = Vec::new();
        let mut not_clear = 0;
        let lin = |i: usize, n: usize, s: f64| s * (i as f64 / (n - 1) as f64 - 0.5);
        for k in 0..nz {
            for jj in 0..ny {
                let j = if k % 2 == 0 { jj } else { ny - 1 - jj };
                for ii in 0..nx {
                    let i = if (j + k) % 2 == 0 { ii } else { nx - 1 - ii };
                    let led = Vector3::new(
                        centre_bf.x + lin(i, nx, sx),
                        centre_bf.y + lin(j, ny, sy),
                        z0 + sz * k as f64 / (nz - 1) as f64,
                    );
                    if !self.in_view(&led) {
                        continue;
                    }
                    let rot = self.preplan_rotation(&led);
                    let tip = led - rot * self.tip_from_led().translation.vector;
                    let pose = Isometry3::from_parts(Translation3::from(tip), rot);
                    if hits_part(&pose) || tip.z < centre_bf.z + self.config.preplan_clearance_m {
                        continue;
                    }
                    let sols = cell.arm().inverse(&pose, &self.setup.tip_frame, Some(&q));
                    if let Some(sol) = sols
                        .ok()
                        .and_then(|s| in_configuration(cell.arm(), &s, &self.setup.clear_joints))
                    {
                        q = sol;
                        if self.is_clear(cell.arm(), &q) {
                            out.push(q);
                        } else {
                            not_clear += 1;
                        }
                    }
                }
            }
        }
        // Low visits: the grid keeps the LED ≥ 11 cm above the cue plane (it rides 7.8 cm
        // above the tip of a tool pointing down), so the cues would be triangulated by
        // extrapolating the models. A 3 × 3 pattern of LED positions just above each cue, the
        // tool tilted until its tip is no lower than the LED, puts samples where the cues are.
        if self.config.cue_visit_height_m > 0.0 {
            let plane = centre_bf.z;
            for c in cues {
                let c_bf = (rough_bf_from_pf * Point3::from(*c)).coords;
                for (dx, dy) in [-1.0, 0.0, 1.0]
                    .iter()
                    .flat_map(|a| [-1.0, 0.0, 1.0].map(|b| (*a, b)))
                {
                    let d = CUE_VISIT_SPREAD_M;
                    let led = c_bf + Vector3::new(d * dx, d * dy, self.config.cue_visit_height_m);
                    if !self.in_view(&led) {
                        continue;
                    }
                    let rot = self.preplan_rotation(&led);
                    let tip = led - rot * self.tip_from_led().translation.vector;
                    let pose = Isometry3::from_parts(Translation3::from(tip), rot);
                    let tool_clear = (0..=8).all(|k| {
                        (pose * Point3::new(0.0, 0.0, -0.025 * k as f64)).z
                            >= plane + CUE_VISIT_CLEARANCE_M
                    });
                    if !tool_clear || hits_part(&pose) {
                        continue;
                    }
                    let found = cell
                        .arm()
                        .inverse(&pose, &self.setup.tip_frame, Some(&q))
                        .ok()
                        .and_then(|s| in_configuration(cell.arm(), &s, &self.setup.clear_joints));
                    if let Some(sol) = found {
                        q = sol;
                        if self.is_clear(cell.arm(), &q) {
                            out.push(q);
                        } else {
                            not_clear += 1;
                        }
                    }
                }
            }
        }
        if out.len() < MIN_FIT_SAMPLES {
            return Err(Error::TooFewPoints {
                what: "preplan poses (reachable, in both views, clear of the part)",
                needed: MIN_FIT_SAMPLES,
                got: out.len(),
            });
        }
        Ok((out, not_clear))
    }

    /// The fixture placed by its nominal orientation with its cues' centroid at `centre_bf`
    /// (the preplan's rough sight of it): good to a few centimetres and degrees.
    fn rough_bf_from_pf(&self, centre_bf: &Vector3<f64>) -> Isometry3<f64> {
        let rot = self.setup.nominal_bf_from_pf.rotation;
        let cues = &self.setup.cues_pf_m;
        let centroid_pf = cues.iter().sum::<Vector3<f64>>() / cues.len() as f64;
        Isometry3::from_parts(Translation3::from(centre_bf - rot * centroid_pf), rot)
    }
}
