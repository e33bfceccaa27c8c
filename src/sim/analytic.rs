//! The analytic sensor mode: detections without rendering, for fast studies and for machines
//! without any graphics adapter.
//!
//! - The LED: its true centre projected through the camera's TRUE model, moved by the burst's
//!   vibration (the mean image offset over the frames, weighted by how lit each frame is, as
//!   the deviation-weighted centroid weights them) and by Gaussian noise of
//!   `analytic.led_sigma_px` per coordinate.
//! - A cue: what the fiducial detector returns in the noise-free limit — the centre of the
//!   disc's image ellipse (64 rim points projected through the TRUE model, distortion
//!   included, and fitted), not the projection of the disc's centre — moved by the first
//!   frame's vibration and Gaussian noise of `analytic.cue_sigma_px`.
//!
//! - A cue partly covered ([`super::CueCover`]): noise of `analytic.covered_cue_sigma_px`,
//!   and missed in a share `analytic.covered_cue_miss_rate` of bursts, as measured on
//!   rendered frames.
//! - The LED's mirror images on glossy surfaces ([`crate::sim::mirror_images`]): each one whose
//!   peak reaches `analytic.mirror_min_peak_dn` is an extra candidate at its true place.
//!
//! Occlusion of the LED by the arm and the tool is decided by the twin (a ray cast:
//! [`super::occlusion`]); a partly hidden LED's biased centre, and cues hidden by the arm, are
//! not modelled.

use nalgebra::{Isometry3, Vector2, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::scene::Scene;
use super::sensor::{on_fraction, BurstDraw};
use crate::camera::{disc_image_centre, Cahvor};
use crate::vision::BlinkCode;

/// A 2-D Gaussian draw of σ per coordinate (zero for σ = 0).
fn gaussian2<R: Rng>(sigma: f64, rng: &mut R) -> Vector2<f64> {
    match Normal::new(0.0, sigma) {
        Ok(n) if sigma > 0.0 => Vector2::new(n.sample(rng), n.sample(rng)),
        _ => Vector2::zeros(),
    }
}

fn vibration_at(scene: &Scene, fps: f64, draw: &BurstDraw, k: usize) -> Vector2<f64> {
    let v = &scene.vibration;
    let t = draw.start_s + k as f64 / fps;
    let w = 2.0 * std::f64::consts::PI * v.frequency_hz * t;
    Vector2::new(
        v.amplitude_px * (w + draw.vibration_phase_rad.0).sin() + draw.drift_px.0,
        v.amplitude_px * (w + draw.vibration_phase_rad.1).sin() + draw.drift_px.1,
    )
}

/// The LED's detection noise alone (px): a Gaussian draw of `analytic.led_sigma_px` per
/// coordinate (a mirror image's position, which the engine only has to reject).
pub fn analytic_noise<R: Rng>(scene: &Scene, rng: &mut R) -> Vector2<f64> {
    gaussian2(scene.analytic.led_sigma_px, rng)
}

/// The LED's detected centre (px) in a camera, or None if it is behind it or off the image.
pub fn analytic_led<R: Rng>(
    scene: &Scene,
    cam: usize,
    model: &Cahvor,
    led_bf: &Vector3<f64>,
    draw: &BurstDraw,
    rng: &mut R,
) -> Option<Vector2<f64>> {
    let blink = BlinkCode {
        period_frames: scene.led.period_frames,
        duty: scene.led.duty,
    };
    analytic_blinking_led(scene, cam, model, led_bf, &blink, draw, rng)
}

/// As [`analytic_led`], for an LED at `led_bf` (BF, m) that blinks with `blink` (one of a
/// tool's several LEDs: the burst's vibration is weighted by its own on-fractions).
pub fn analytic_blinking_led<R: Rng>(
    scene: &Scene,
    cam: usize,
    model: &Cahvor,
    led_bf: &Vector3<f64>,
    blink: &BlinkCode,
    draw: &BurstDraw,
    rng: &mut R,
) -> Option<Vector2<f64>> {
    let c = &scene.cameras[cam];
    let uv = model.project(led_bf)?;
    let (mut sum, mut wsum) = (Vector2::zeros(), 0.0);
    for k in 0..scene.led.burst_frames {
        let f = on_fraction(
            k as f64,
            blink.period_frames,
            blink.duty,
            draw.blink_phase_frames,
        );
        sum += f * vibration_at(scene, c.fps, draw, k);
        wsum += f;
    }
    let shift = if wsum > 0.0 {
        sum / wsum
    } else {
        Vector2::zeros()
    };
    let noisy = uv + shift + gaussian2(scene.analytic.led_sigma_px, rng);
    let inside = noisy.x >= 0.0
        && noisy.y >= 0.0
        && noisy.x <= (c.width - 1) as f64
        && noisy.y <= (c.height - 1) as f64;
    inside.then_some(noisy)
}

/// The cues' detected centres (px) in a camera, in the order of `cues_bf`; None for a cue
/// behind the camera or off the image, and for the partly covered cue `covered` (index into
/// `cues_bf`, [`super::CueCover`]) in a share `analytic.covered_cue_miss_rate` of bursts.
/// The covered cue's noise is `analytic.covered_cue_sigma_px`.
#[allow(clippy::too_many_arguments)]
pub fn analytic_cues<R: Rng>(
    scene: &Scene,
    cam: usize,
    model: &Cahvor,
    bf_from_pf: &Isometry3<f64>,
    cues_bf: &[Vector3<f64>],
    covered: Option<usize>,
    draw: &BurstDraw,
    rng: &mut R,
) -> Vec<Option<Vector2<f64>>> {
    let c = &scene.cameras[cam];
    let a = &scene.analytic;
    let normal = bf_from_pf.rotation * Vector3::y();
    let shift = vibration_at(scene, c.fps, draw, 0);
    cues_bf
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let is_covered = covered == Some(k);
            let sigma = match a.covered_cue_sigma_px {
                Some(s) if is_covered => s,
                _ => a.cue_sigma_px,
            };
            let uv = disc_image_centre(model, p, &normal, scene.fixture.cue_radius_m)?
                + shift
                + gaussian2(sigma, rng);
            if is_covered
                && a.covered_cue_miss_rate > 0.0
                && rng.random_bool(a.covered_cue_miss_rate)
            {
                return None;
            }
            let inside = uv.x >= 0.0
                && uv.y >= 0.0
                && uv.x <= (c.width - 1) as f64
                && uv.y <= (c.height - 1) as f64;
            inside.then_some(uv)
        })
        .collect()
}
