//! Telling a tool's LEDs apart by how they blink.
//!
//! Each LED of a tool blinks as a square wave of its own: period `P` frames, on for a share `d`
//! of it (its [`BlinkCode`]), not synchronised with the camera, so each frame's exposure sees
//! it on for a fraction ([`on_fraction`]) that depends on the unknown phase. A detected LED's
//! code is read from its light over the burst:
//!
//! 1. **Signal.** Per frame, the mean `G + B` over the 3 × 3 pixels at the detection's centre,
//!    the frame's room-light gain divided out (a flickering lamp scales the background, which
//!    would otherwise add its own rhythm).
//! 2. **Match.** For every code, every phase (64 steps over the period) and every brightness
//!    `K` (1, 2, 4, 8 times the sensor's full scale: a bright LED clips at any on-fraction
//!    above `1/K`), the expected signal is `min(K f_k, 1)`; the match is its Pearson
//!    correlation with the signal over the burst (scale- and offset-free). A code's score is
//!    its best match.
//! 3. **Choice.** The best code wins if its score is at least [`MIN_CODE_SCORE`] and beats the
//!    next code's by [`MIN_CODE_MARGIN`]; otherwise the LED's code is unknown (None), never a
//!    guess.
//!
//! Codes far apart in period (3 and 5 frames, both at half duty) are told apart in a burst of
//! 10 frames; the same period at two phases is not (the phase is not synchronised).

use image::RgbImage;
use nalgebra::Vector2;

/// An LED's blink: a square wave of `period_frames` camera frames, on for `duty` of it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlinkCode {
    /// The period (camera frames, > 1).
    pub period_frames: f64,
    /// The share of the period the LED is on (0, 1).
    pub duty: f64,
}

/// The best code's score must reach this (Pearson correlation).
pub const MIN_CODE_SCORE: f64 = 0.8;
/// ... and beat the next code's by this much.
pub const MIN_CODE_MARGIN: f64 = 0.1;

/// Phase steps tried over one period.
const PHASE_STEPS: usize = 64;
/// Brightnesses tried, in units of the sensor's full scale.
const BRIGHTNESS: [f64; 4] = [1.0, 2.0, 4.0, 8.0];

/// Fraction of frame `k`'s exposure `[k, k + 1]` (in frames) during which a square wave of
/// `period` frames, on for `duty` of it from phase `phase` (frames), is on. Exact: the
/// difference of the wave's running integral at the exposure's ends.
pub fn on_fraction(k: f64, period: f64, duty: f64, phase: f64) -> f64 {
    let on_len = duty * period;
    let cum = |t: f64| {
        let n = (t / period).floor();
        n * on_len + (t - n * period).min(on_len)
    };
    cum(k + 1.0 - phase) - cum(k - phase)
}

/// The Pearson correlation of `a` and `b` (equal lengths); 0 when either is constant.
fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 0.0;
    }
    sab / (saa * sbb).sqrt()
}

/// A code's score for a per-frame signal: its best match over phase and brightness (module
/// docs, step 2).
pub fn code_score(signal: &[f64], code: &BlinkCode) -> f64 {
    let mut best = f64::NEG_INFINITY;
    let mut expected = vec![0.0; signal.len()];
    for step in 0..PHASE_STEPS {
        let phase = code.period_frames * step as f64 / PHASE_STEPS as f64;
        for k_bright in BRIGHTNESS {
            for (k, e) in expected.iter_mut().enumerate() {
                let f = on_fraction(k as f64, code.period_frames, code.duty, phase);
                *e = (k_bright * f).min(1.0);
            }
            best = best.max(correlation(signal, &expected));
        }
    }
    best
}

/// Which of `codes` a per-frame signal blinks with (module docs, step 3): its index, or None
/// when no code fits well enough or two fit alike.
pub fn identify_blink(signal: &[f64], codes: &[BlinkCode]) -> Option<usize> {
    let mut scores: Vec<(usize, f64)> = codes
        .iter()
        .enumerate()
        .map(|(i, c)| (i, code_score(signal, c)))
        .collect();
    scores.sort_by(|a, b| b.1.total_cmp(&a.1));
    let (best, score) = *scores.first()?;
    let next = scores.get(1).map_or(f64::NEG_INFINITY, |s| s.1);
    (score >= MIN_CODE_SCORE && score - next >= MIN_CODE_MARGIN).then_some(best)
}

/// The light at `uv_px` over a burst (module docs, step 1): per frame, the mean `G + B` of the
/// 3 × 3 pixels around it (grey levels), divided by the frame's room-light gain (`gains`, one
/// per frame; see [`super::BurstStats`]).
pub fn led_signal(frames: &[&RgbImage], gains: &[f64], uv_px: &Vector2<f64>) -> Vec<f64> {
    frames
        .iter()
        .zip(gains)
        .map(|(f, g)| {
            let (w, h) = (f.width() as i64, f.height() as i64);
            let (cu, cv) = (uv_px.x.round() as i64, uv_px.y.round() as i64);
            let mut sum = 0.0;
            let mut n = 0.0;
            for v in (cv - 1).max(0)..=(cv + 1).min(h - 1) {
                for u in (cu - 1).max(0)..=(cu + 1).min(w - 1) {
                    let p = f.get_pixel(u as u32, v as u32);
                    sum += p[1] as f64 + p[2] as f64;
                    n += 1.0;
                }
            }
            if n > 0.0 {
                sum / n / g.max(1e-6)
            } else {
                0.0
            }
        })
        .collect()
}
