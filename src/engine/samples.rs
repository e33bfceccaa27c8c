//! The engine's data for eq 4: every LED sample — where the robot says the LED was (BF) and
//! where each camera saw it (CS_i) — and the weighted refit of the camera models from them.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{fit_cahvor, Cahvor, FitOptions, Observation};
use crate::error::{Error, Result};

/// Which stage took a sample.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum SampleStage {
    /// The preplan's sweep of the volume.
    Preplan,
    /// An approach step of the teach stage toward the named target.
    Teach {
        /// The target's id.
        target: String,
    },
    /// The LED check before a re-teach.
    Check,
}

/// One LED sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    /// The LED centre as the controller reports it (nominal kinematics), BF (m).
    pub led_bf_m: Vector3<f64>,
    /// The LED's image position in each camera (px); None where it was not seen.
    pub uv_px: Vec<Option<Vector2<f64>>>,
    /// The stage that took it.
    pub stage: SampleStage,
    /// Set when a fit found this sample an outlier in that camera (then it is left out).
    #[serde(default)]
    pub outlier: Vec<bool>,
    /// Which of the tool's LEDs it is (the index into the setup's LEDs; 0 for a one-LED
    /// tool).
    #[serde(default)]
    pub led: usize,
}

impl Sample {
    /// A sample at the reported LED position `led_bf_m` seen at `uv_px`, no outliers yet.
    pub fn new(
        led_bf_m: Vector3<f64>,
        uv_px: Vec<Option<Vector2<f64>>>,
        stage: SampleStage,
    ) -> Self {
        Sample::of_led(0, led_bf_m, uv_px, stage)
    }

    /// As [`Sample::new`], of the tool's LED number `led` (the setup's order).
    pub fn of_led(
        led: usize,
        led_bf_m: Vector3<f64>,
        uv_px: Vec<Option<Vector2<f64>>>,
        stage: SampleStage,
    ) -> Self {
        let n = uv_px.len();
        Sample {
            led_bf_m,
            uv_px,
            stage,
            outlier: vec![false; n],
            led,
        }
    }
}

/// One sample from repeated observations of one LED at one pose: in each camera, the mean
/// image position (px) of the observations that saw it (None where none did). The first
/// observation gives the LED, its reported position and the stage; None for no observations.
/// The mean of n observations has 1/√n of one detection's noise, while the sample keeps the
/// weight of one pose in the fits.
pub fn mean_sample(observations: &[Sample]) -> Option<Sample> {
    let first = observations.first()?;
    let cameras = first.uv_px.len();
    let uv_px = (0..cameras)
        .map(|cam| {
            let seen: Vec<Vector2<f64>> = observations
                .iter()
                .filter_map(|s| *s.uv_px.get(cam)?)
                .collect();
            (!seen.is_empty()).then(|| seen.iter().sum::<Vector2<f64>>() / seen.len() as f64)
        })
        .collect();
    Some(Sample::of_led(
        first.led,
        first.led_bf_m,
        uv_px,
        first.stage.clone(),
    ))
}

/// The outcome of refitting one camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefitReport {
    /// The camera's index.
    pub camera: usize,
    /// Samples used.
    pub samples: usize,
    /// Weighted-fit RMS residual over the used samples (px).
    pub rms_px: f64,
    /// Samples newly marked as outliers.
    pub new_outliers: usize,
}

/// A sample whose residual exceeds `OUTLIER_FACTOR ×` the fit's median residual and
/// `OUTLIER_FLOOR_PX` is a false or biased detection (a reflection, an LED half hidden by the
/// tool) and is left out of the fit. The median, not the RMS, so that the outliers themselves
/// do not widen the limit. For Gaussian noise of σ per coordinate the median residual is
/// 1.18 σ, so the limit is 3.5 σ (0.2 % of good samples lost); in the twin good samples'
/// median is ~0.06 px and LEDs half hidden by the tool sit 0.2–0.9 px off.
const OUTLIER_FACTOR: f64 = 3.0;
/// See [`OUTLIER_FACTOR`] (px).
const OUTLIER_FLOOR_PX: f64 = 0.15;
/// Rounds of outlier rejection (each refits without the samples the last one marked).
const OUTLIER_ROUNDS: usize = 3;
/// Fewest samples a camera needs for an 18-parameter fit with a margin.
pub const MIN_FIT_SAMPLES: usize = 20;

/// The weight `W_k = 1 + near_weight·exp(−(d/r)²)` of a sample at `led_bf`, with `d` its
/// distance to `focus_bf` (the LED's place when the tip is at the current target), or 1 with
/// no focus (preplan: equal weights, as the paper's section III-B).
pub fn sample_weight(
    led_bf: &Vector3<f64>,
    focus_bf: Option<&Vector3<f64>>,
    near_weight: f64,
    near_radius_m: f64,
) -> f64 {
    match focus_bf {
        None => 1.0,
        Some(f) => {
            let d = (led_bf - f).norm() / near_radius_m;
            1.0 + near_weight * (-d * d).exp()
        }
    }
}

/// Refits camera `cam`'s model to the samples, warm-started from `model`, weighted around
/// `focus_bf`; marks outliers and fits again without them (at most `OUTLIER_ROUNDS` fits). A
/// failed fit is an error and leaves `model` unchanged (the caller keeps the previous model).
/// `no_skew` holds the image axes orthogonal ([`FitOptions::no_skew`]).
pub fn refit_camera(
    samples: &mut [Sample],
    cam: usize,
    model: &mut Cahvor,
    focus_bf: Option<&Vector3<f64>>,
    near_weight: f64,
    near_radius_m: f64,
    no_skew: bool,
) -> Result<RefitReport> {
    let mut new_outliers = 0;
    let mut pass = 0;
    loop {
        let (obs, index): (Vec<Observation>, Vec<usize>) = samples
            .iter()
            .enumerate()
            .filter_map(|(k, s)| {
                let uv = (*s.uv_px.get(cam)?)?;
                if s.outlier.get(cam).copied().unwrap_or(false) {
                    return None;
                }
                let mut o = Observation::new(s.led_bf_m, uv);
                o.weight = sample_weight(&s.led_bf_m, focus_bf, near_weight, near_radius_m);
                Some((o, k))
            })
            .unzip();
        if obs.len() < MIN_FIT_SAMPLES {
            return Err(Error::TooFewPoints {
                what: "camera fit (LED samples seen by the camera)",
                needed: MIN_FIT_SAMPLES,
                got: obs.len(),
            });
        }
        let options = FitOptions {
            no_skew,
            ..FitOptions::default()
        };
        let fit = fit_cahvor(&obs, model, &options)?;
        let mut norms: Vec<f64> = fit.residuals_px.iter().map(|r| r.norm()).collect();
        norms.sort_by(f64::total_cmp);
        let median = norms[norms.len() / 2];
        let limit = (OUTLIER_FACTOR * median).max(OUTLIER_FLOOR_PX);
        let mut marked = 0;
        if pass + 1 < OUTLIER_ROUNDS {
            for (r, &k) in fit.residuals_px.iter().zip(&index) {
                if r.norm() > limit {
                    let s = &mut samples[k];
                    s.outlier.resize(s.uv_px.len(), false);
                    s.outlier[cam] = true;
                    marked += 1;
                }
            }
        }
        new_outliers += marked;
        if marked == 0 || pass + 1 >= OUTLIER_ROUNDS {
            *model = fit.model;
            return Ok(RefitReport {
                camera: cam,
                samples: obs.len(),
                rms_px: fit.rms_px,
                new_outliers,
            });
        }
        pass += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each camera's mean is over the observations that saw the LED there; a camera that saw
    /// it in none stays unseen.
    #[test]
    fn the_mean_sample_takes_each_camera_over_its_own_sightings() {
        let p = Vector3::new(0.5, 0.1, 0.3);
        let obs = |a: Option<(f64, f64)>, b: Option<(f64, f64)>| {
            let uv = [a, b]
                .iter()
                .map(|o| o.map(|(u, v)| Vector2::new(u, v)))
                .collect();
            Sample::of_led(1, p, uv, SampleStage::Preplan)
        };
        let m = mean_sample(&[
            obs(Some((10.0, 20.0)), None),
            obs(Some((12.0, 22.0)), None),
            obs(None, None),
        ])
        .unwrap();
        assert_eq!(m.uv_px, vec![Some(Vector2::new(11.0, 21.0)), None]);
        assert_eq!((m.led, m.led_bf_m), (1, p));
        assert_eq!(m.outlier, vec![false, false]);
        assert!(mean_sample(&[]).is_none());
    }
}
