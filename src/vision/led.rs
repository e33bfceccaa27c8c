//! Blinking-LED detection in a burst of frames (paper IV-B).
//!
//! 1. Per-pixel mean and standard deviation of `G + B` over the burst ([`BurstStats`]), each
//!    frame's room-light gain divided out (flickering lamps: see [`BurstStats`]'s module).
//! 2. The threshold adapts to the burst: `k ×` the sensor's temporal noise (the median
//!    standard deviation, where nothing blinks), never below a floor.
//! 3. Pixels above it are labelled into connected components (8-connected,
//!    `imageproc::region_labelling`) inside their bounding box only, so the cost does not grow
//!    with the image. A pixel of a still highlight that clips in the flicker's bright frames
//!    (see step 4) is left out first: it varies, but it is no LED's light, and beside an LED
//!    (a white tool body around the LED's clip) it would join the LED's component and pull
//!    its centre by pixels.
//! 4. A component is an LED if its mean is also high: its brightest mean exceeds the image's
//!    median mean by the threshold (a blinking LED is bright while on; a flickering shadow is
//!    not), and if motion cannot explain it: where a bright edge shakes by `A` px (vibration of
//!    the camera support), a pixel's deviation is at most about `A |∇ mean|`, so a component
//!    whose every pixel's deviation is below `max_motion_px · |∇ mean|` there is a moving
//!    edge. An LED varies most where the mean image is flat, at its centre — or, when it
//!    saturates while on or is on for part of a frame, on its rim, where the mean is steep but
//!    its centre still varies more than motion explains.
//!    And it must vary at least `min_peak_snr` thresholds at its peak (see
//!    [`LedOptions::min_peak_snr`]). A still highlight that clips in the brightest frames of a
//!    flickering light — one whose unclipped frames agree, gain divided out, on a level bright
//!    enough to clip in the others (a blinking light's unclipped frames are its off frames,
//!    far too dark) — is no LED: its pixels were left out at step 3.
//! 5. Its centre is the centroid of the standard-deviation image over the component's box
//!    grown by 2 px, weighted by `std − 2σ_noise` (clipped at 0). A pixel's deviation is
//!    proportional to how much LED light it receives (on/off amplitude × √(p(1 − p))), so this
//!    is the centroid of the LED's light, immune to a static background. Written by hand:
//!    imageproc has no weighted centroid.
//! 6. Shape: area, the eigenvalues of the weighted second moments (elongation), and a
//!    confidence in [0, 1] = SNR term × roundness term.
//! 7. Bayer frames ([`LedOptions::bayer`]): the demosaiced G + B of a small light is biased
//!    toward the green and blue sites' lattices (on synthetic bursts through an RGGB mosaic
//!    and bilinear demosaic: 0.065 px RMS, 0.13 px at worst, against 0.035 px on full RGB), so
//!    the centre is taken again on the mosaic, which the bilinear demosaic keeps: each pixel's
//!    own sample, its channel scaled by the LED's colour (measured over the light itself), so
//!    that all pixels sample the LED's light as a monochrome sensor would. The threshold's noise
//!    is measured on the mosaic too (the demosaic's interpolation hides a fifth of it).
//! 8. With [`LedCentre::BlinkAmplitude`] the centre is instead the centroid of each pixel's
//!    blink amplitude: the regression coefficient of its light over the burst on the LED's
//!    own on/off signal (on a Bayer sensor each pixel's own sample, as in step 7). The
//!    camera's vibration shakes a still edge near the LED; its deviation then biases step 5's
//!    centroid (a near-tip LED over the part in the twin: 0.1–0.2 px), its amplitude
//!    hardly does (docs/findings.md, "The rendered LED shaken by the camera's vibration").
//!    Still highlights that clip are left out of it, each with its mirror image about the
//!    centre so far (so that the LED's light left stays symmetric), and the centre is taken
//!    twice, the LED's signal read again at the first (docs/findings.md, "The upper LED
//!    beside the white nozzle").

use super::components::label_components;
use image::{GrayImage, Luma, RgbImage};
use nalgebra::Vector2;

use super::blink_code::{identify_blink, led_signal, BlinkCode};
use super::burst_stats::BurstStats;
use crate::error::Result;

/// Options of [`detect_leds`]. `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LedOptions {
    /// Threshold on the standard deviation, in units of the burst's noise σ. Default 8.
    pub noise_factor: f32,
    /// Smallest threshold (grey levels of G + B), for nearly noise-free frames. Default 6.
    pub min_threshold: f32,
    /// Smallest LED area above threshold (px). Default 2.
    pub min_area_px: usize,
    /// Smallest peak deviation of an LED, in units of the threshold. Default 2: under
    /// flickering room light a still highlight that clips in the brightest frames cannot be
    /// corrected there and varies up to about 1.6 thresholds (the fixture's white cues in the
    /// twin at 25 % flicker); the twin's LED varies 5 thresholds.
    pub min_peak_snr: f32,
    /// Largest LED area above threshold (px). Default 2000.
    pub max_area_px: usize,
    /// Image motion (px) that edge flicker is attributed to (see the module docs). Default 1.
    pub max_motion_px: f32,
    /// The frames are RGGB Bayer mosaics demosaiced bilinearly (a one-chip colour camera, or
    /// raw frames put through [`super::demosaic_bilinear`]): each centre is refined on the
    /// mosaic (see the module docs). Default false.
    pub bayer: bool,
    /// How each LED's centre is taken (module docs, steps 5, 7 and 8). Default
    /// [`LedCentre::BlinkAmplitude`].
    pub centre: LedCentre,
}

/// How [`detect_leds`] takes a detected LED's centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LedCentre {
    /// The centroid of each pixel's standard deviation over the burst (module docs, step 5;
    /// on a Bayer sensor step 7).
    Deviation,
    /// The centroid of each pixel's blink amplitude: the regression of its light over the
    /// burst on the LED's own on/off signal (module docs, step 8). A still edge near the LED
    /// that the camera's vibration shakes varies too, and biases the deviation's centroid;
    /// it does not vary with the LED's blink. Where the LED's own light does not change over
    /// the burst, [`LedCentre::Deviation`]'s centre is kept.
    #[default]
    BlinkAmplitude,
}

impl Default for LedOptions {
    fn default() -> Self {
        LedOptions {
            noise_factor: 8.0,
            min_threshold: 6.0,
            min_area_px: 2,
            min_peak_snr: 2.0,
            max_area_px: 2000,
            max_motion_px: 1.0,
            bayer: false,
            centre: LedCentre::BlinkAmplitude,
        }
    }
}

/// One detected LED.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LedDetection {
    /// Sub-pixel centre in CS_i (px; (0, 0) the centre of the top-left pixel).
    pub uv: Vector2<f64>,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// Pixels above the threshold.
    pub area_px: usize,
    /// Largest standard deviation in the region (grey levels of G + B).
    pub peak_std: f64,
    /// Ratio of the small to the large axis of the weighted second moments (1 = round).
    pub roundness: f64,
    /// The threshold used (grey levels of G + B).
    pub threshold: f64,
}

/// Detects blinking LEDs in a burst (RGB frames of one size, ≥ 2; about 10 for an LED blinking
/// at a third of the frame rate). Returns zero, one or several detections, most confident first.
pub fn detect_leds(frames: &[&RgbImage], options: &LedOptions) -> Result<Vec<LedDetection>> {
    let stats = BurstStats::from_frames(frames)?;
    Ok(detect_in(frames, &stats, options))
}

/// [`detect_leds`], each detection with the index of the one of `codes` it blinks with, or
/// None where none fits or two fit alike ([`super::identify_blink`]): a tool's LEDs told
/// apart, each with its identity. A mirror image blinks with its LED and gets its code.
pub fn detect_coded_leds(
    frames: &[&RgbImage],
    options: &LedOptions,
    codes: &[BlinkCode],
) -> Result<Vec<(LedDetection, Option<usize>)>> {
    let stats = BurstStats::from_frames(frames)?;
    Ok(detect_in(frames, &stats, options)
        .into_iter()
        .map(|d| {
            let code = (!codes.is_empty())
                .then(|| identify_blink(&led_signal(frames, &stats.gains, &d.uv), codes))
                .flatten();
            (d, code)
        })
        .collect())
}

/// [`detect_leds`] on the burst's statistics `stats`.
fn detect_in(frames: &[&RgbImage], stats: &BurstStats, options: &LedOptions) -> Vec<LedDetection> {
    let noise = if options.bayer {
        mosaic_noise_std(frames, stats)
    } else {
        stats.noise_std()
    };
    let mut found = detect_with_noise(stats, Some(frames), options, noise);
    for d in &mut found {
        let refined = match options.centre {
            LedCentre::Deviation if options.bayer => centre_on_mosaic(frames, stats, d, noise),
            LedCentre::Deviation => None,
            // Where the blink gives no centre, the deviation's is kept (on a Bayer sensor
            // the one on the mosaic).
            LedCentre::BlinkAmplitude => centre_by_blink(frames, stats, d, noise, options.bayer)
                .map(|first| {
                    // The LED's signal read again at the first centre.
                    let again = LedDetection { uv: first, ..*d };
                    centre_by_blink(frames, stats, &again, noise, options.bayer).unwrap_or(first)
                })
                .or_else(|| {
                    options
                        .bayer
                        .then(|| centre_on_mosaic(frames, stats, d, noise))
                        .flatten()
                }),
        };
        if let Some(uv) = refined {
            d.uv = uv;
        }
    }
    found
}

/// The LED's centre from its blink (module docs, step 8): the LED's light over the burst `s_k`
/// ([`led_signal`] at the detection, scaled to 0 when off and 1 when fully on); per pixel of
/// the detection's box grown by 3 px, the regression coefficient of its light on `s_k` (its
/// own Bayer site's sample when `bayer`, else G + B; each frame's room-light gain divided
/// out), less twice that coefficient's noise; on a Bayer sensor each channel scaled to
/// green's ([`colour_balanced_centroid`]); their centroid. The coefficient is the LED's on/off
/// amplitude at the pixel. A still edge shaken by the camera's vibration adds to a pixel's
/// deviation whatever the sign of the shift, but to the coefficient only as far as the shake
/// follows the blink. None when the LED's signal does not change over the burst or the box
/// shows no light.
fn centre_by_blink(
    frames: &[&RgbImage],
    stats: &BurstStats,
    d: &LedDetection,
    noise: f32,
    bayer: bool,
) -> Option<Vector2<f64>> {
    let signal = led_signal(frames, &stats.gains, &d.uv);
    let (lo, hi) = signal
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if hi - lo <= 2.0 * noise as f64 {
        return None;
    }
    let s: Vec<f64> = signal.iter().map(|x| (x - lo) / (hi - lo)).collect();
    let s_mean = s.iter().sum::<f64>() / s.len() as f64;
    let s_var: f64 = s.iter().map(|x| (x - s_mean).powi(2)).sum();
    // A channel's noise is the G + B noise over √2.
    let pixel_noise = if bayer {
        noise as f64 / std::f64::consts::SQRT_2
    } else {
        noise as f64
    };
    let floor = 2.0 * pixel_noise / s_var.sqrt();
    let (w, h) = (stats.width as usize, stats.height as usize);
    let reach = ((d.area_px as f64 / std::f64::consts::PI).sqrt() + 3.0).ceil() as usize;
    let (cu, cv) = (d.uv.x.round() as usize, d.uv.y.round() as usize);
    let (u0, v0) = (cu.saturating_sub(reach), cv.saturating_sub(reach));
    let (u1, v1) = ((cu + reach).min(w - 1), (cv + reach).min(h - 1));
    let mut cells = Vec::with_capacity((u1 - u0 + 1) * (v1 - v0 + 1));
    let mut light = vec![0.0; frames.len()];
    // A still highlight that clips in the flicker's bright frames (a white tool body beside
    // the LED) varies with the gains, not the LED: its coefficient on the blink is not the
    // LED's light. It is left out, and so is its mirror image about the centre so far, so
    // that the LED's light left keeps its symmetry (the LED's halo over the highlight is
    // lost with it).
    let highlight = |u: i64, v: i64| {
        u >= 0
            && v >= 0
            && (u as usize) < w
            && (v as usize) < h
            && clipped_still_highlight(frames, &stats.gains, v as usize * w + u as usize)
    };
    let masked: Vec<bool> = (v0..=v1)
        .flat_map(|v| (u0..=u1).map(move |u| (u, v)))
        .map(|(u, v)| highlight(u as i64, v as i64))
        .collect();
    let any_masked = masked.iter().any(|&m| m);
    let row = u1 - u0 + 1;
    for v in v0..=v1 {
        for u in u0..=u1 {
            if any_masked {
                let (mu, mv) = (
                    (2.0 * d.uv.x - u as f64).round() as i64,
                    (2.0 * d.uv.y - v as f64).round() as i64,
                );
                let mirrored = if (u0 as i64..=u1 as i64).contains(&mu)
                    && (v0 as i64..=v1 as i64).contains(&mv)
                {
                    masked[(mv as usize - v0) * row + (mu as usize - u0)]
                } else {
                    highlight(mu, mv)
                };
                if masked[(v - v0) * row + (u - u0)] || mirrored {
                    continue;
                }
            }
            let c = if bayer {
                super::bayer::site_channel(u, v)
            } else {
                1
            };
            for ((x, f), g) in light.iter_mut().zip(frames).zip(&stats.gains) {
                let p = &f.as_raw()[3 * (v * w + u)..3 * (v * w + u) + 3];
                let dn = if bayer {
                    p[c] as f64
                } else {
                    p[1] as f64 + p[2] as f64
                };
                *x = dn / g;
            }
            let x_mean = light.iter().sum::<f64>() / light.len() as f64;
            let amplitude = light
                .iter()
                .zip(&s)
                .map(|(x, sk)| (x - x_mean) * (sk - s_mean))
                .sum::<f64>()
                / s_var;
            cells.push((u as f64, v as f64, c, (amplitude - floor).max(0.0)));
        }
    }
    colour_balanced_centroid(&cells)
}

/// A clipped grey level: a channel at or above it has reached the sensor's full scale.
const CLIPPED_DN: f64 = 250.0;

/// Whether pixel `i` is a still highlight that clips under flickering light. Its brighter of
/// G and B is clipped in some frames; in the others it is unclipped and, each frame's gain
/// (`gains`) divided out, the same level `x` within 10 %; and `x` is bright enough to clip
/// in each clipped frame (`x g_k ≥ 0.9 × full scale`). Such a highlight deviates over the
/// burst only because it clips (the burst statistics keep a clipped sample as it is, its
/// light unknown). A blinking light clips in its on frames and shows what is under it in
/// its off frames, far too dark to clip.
fn clipped_still_highlight(frames: &[&RgbImage], gains: &[f64], i: usize) -> bool {
    let mut unclipped = Vec::with_capacity(frames.len());
    let mut clipped_gains = Vec::with_capacity(frames.len());
    for (f, g) in frames.iter().zip(gains) {
        let p = &f.as_raw()[3 * i..3 * i + 3];
        let top = p[1].max(p[2]) as f64;
        if top >= CLIPPED_DN {
            clipped_gains.push(*g);
        } else {
            unclipped.push(top / g.max(1e-6));
        }
    }
    if clipped_gains.is_empty() || unclipped.is_empty() {
        return false;
    }
    let (lo, hi) = unclipped
        .iter()
        .fold((f64::MAX, 0.0f64), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
    let x = unclipped.iter().sum::<f64>() / unclipped.len() as f64;
    hi <= 1.1 * lo && clipped_gains.iter().all(|g| x * g >= 0.9 * CLIPPED_DN)
}

/// The standard deviation over the burst of pixel (u, v)'s own Bayer sample (its RGGB site's
/// channel in frames `w` pixels wide), each frame's room-light gain divided out.
fn site_std(frames: &[&RgbImage], gains: &[f64], w: usize, u: usize, v: usize) -> f64 {
    let c = super::bayer::site_channel(u, v);
    let n = frames.len() as f64;
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for (f, g) in frames.iter().zip(gains) {
        let x = f.as_raw()[3 * (v * w + u) + c] as f64 / g;
        s1 += x;
        s2 += x * x;
    }
    (s2 / n - (s1 / n).powi(2)).max(0.0).sqrt()
}

/// The sensor's temporal noise in G + B grey levels of a full-colour pixel, from the mosaic
/// behind Bayer frames: the median over a sparse grid of pixels (every 3rd column of every
/// 3rd row: all four sites) of their own sample's standard deviation over the burst (gains
/// divided out), times √2. The demosaiced G + B averages neighbours and is smoother (its
/// median deviation is about 0.8 of this), which would lower the threshold below the clipped
/// highlights' flicker.
fn mosaic_noise_std(frames: &[&RgbImage], stats: &BurstStats) -> f32 {
    let (w, h) = (stats.width as usize, stats.height as usize);
    let mut sds: Vec<f64> = Vec::with_capacity(w * h / 9 + 1);
    for v in (0..h).step_by(3) {
        for u in (0..w).step_by(3) {
            sds.push(site_std(frames, &stats.gains, w, u, v));
        }
    }
    let mid = sds.len() / 2;
    sds.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
    (sds[mid] * std::f64::consts::SQRT_2) as f32
}

/// The LED's centre from the Bayer mosaic behind demosaiced frames (module docs, step 7):
/// per pixel of the detection's box grown by 3 px, the standard deviation over the burst of
/// its own site's sample (each frame's room-light gain divided out), less 1.5 σ of the noise;
/// each channel's deviations scaled to green's by the ratio of their means over the box (the
/// LED's colour), so that every pixel samples the LED's light alike; their centroid. None
/// when the box shows no green or no light.
fn centre_on_mosaic(
    frames: &[&RgbImage],
    stats: &BurstStats,
    d: &LedDetection,
    noise: f32,
) -> Option<Vector2<f64>> {
    let (w, h) = (stats.width as usize, stats.height as usize);
    let reach = ((d.area_px as f64 / std::f64::consts::PI).sqrt() + 3.0).ceil() as usize;
    let (cu, cv) = (d.uv.x.round() as usize, d.uv.y.round() as usize);
    let (u0, v0) = (cu.saturating_sub(reach), cv.saturating_sub(reach));
    let (u1, v1) = ((cu + reach).min(w - 1), (cv + reach).min(h - 1));
    // One channel's noise: the burst's noise is that of G + B.
    // 1.5 σ of one channel: tried 1, 1.5, 2 on the synthetic Bayer bursts (2 grey levels of
    // noise): 0.064, 0.047, 0.053 px RMS — lower lets background noise in, higher cuts the
    // LED's rim.
    let floor = 1.5 * noise as f64 / std::f64::consts::SQRT_2;
    let mut cells = Vec::with_capacity((u1 - u0 + 1) * (v1 - v0 + 1));
    for v in v0..=v1 {
        for u in u0..=u1 {
            let c = super::bayer::site_channel(u, v);
            let wgt = (site_std(frames, &stats.gains, w, u, v) - floor).max(0.0);
            cells.push((u as f64, v as f64, c, wgt));
        }
    }
    colour_balanced_centroid(&cells)
}

/// The centroid of weighted pixels `(u, v, channel, weight)` (px), each channel's weights
/// scaled to green's by the ratio of their means (the LED's colour), so that every pixel
/// samples the LED's light alike; a channel the LED hardly lights (under 5 % of green) is left
/// out, not amplified. None when green or the whole has no weight.
fn colour_balanced_centroid(cells: &[(f64, f64, usize, f64)]) -> Option<Vector2<f64>> {
    let (mut sum_c, mut count_c) = ([0.0f64; 3], [0usize; 3]);
    for &(_, _, c, wgt) in cells {
        sum_c[c] += wgt;
        count_c[c] += 1;
    }
    let mean = |c: usize| sum_c[c] / count_c[c].max(1) as f64;
    let green = mean(1);
    if green <= 0.0 {
        return None;
    }
    let scale = [0, 1, 2].map(|c| {
        let m = mean(c);
        if m > 0.05 * green {
            green / m
        } else {
            0.0
        }
    });
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for &(u, v, c, wgt) in cells {
        let x = wgt * scale[c];
        sw += x;
        su += x * u;
        sv += x * v;
    }
    (sw > 0.0).then(|| Vector2::new(su / sw, sv / sw))
}

/// [`detect_leds`] on accumulated statistics. Without the frames, a still highlight that
/// clips under flickering light is told from a blinking light by its deviation alone
/// ([`LedOptions::min_peak_snr`]), not by its darkest frame.
pub fn detect_leds_in_stats(stats: &BurstStats, options: &LedOptions) -> Vec<LedDetection> {
    detect_with_noise(stats, None, options, stats.noise_std())
}

/// [`detect_leds_in_stats`] with the sensor's noise `noise` (G + B grey levels) given, and
/// the frames when there are any.
fn detect_with_noise(
    stats: &BurstStats,
    frames: Option<&[&RgbImage]>,
    options: &LedOptions,
    noise: f32,
) -> Vec<LedDetection> {
    let (w, h) = (stats.width as usize, stats.height as usize);
    let threshold = (options.noise_factor * noise).max(options.min_threshold);
    // Candidate pixels and their bounding box. A still highlight that clips in the
    // flicker's bright frames varies too; it is left out pixel by pixel, so that it neither
    // joins an LED beside it (a white tool body) nor stands as a light of its own.
    let mut candidates = stats.pixels_above(threshold);
    if let Some(f) = frames {
        candidates.retain(|&i| !clipped_still_highlight(f, &stats.gains, i));
    }
    if candidates.is_empty() {
        return Vec::new();
    }
    let (mut u0, mut v0, mut u1, mut v1) = (w, h, 0, 0);
    for &i in &candidates {
        let (u, v) = (i % w, i / w);
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    let (bw, bh) = ((u1 - u0 + 1) as u32, (v1 - v0 + 1) as u32);
    let mut mask = GrayImage::new(bw, bh);
    for &i in &candidates {
        mask.put_pixel((i % w - u0) as u32, (i / w - v0) as u32, Luma([255]));
    }
    let labels = label_components(&mask, 0);
    let n_labels = labels.pixels().map(|p| p[0]).max().unwrap_or(0) as usize;
    // Per component: area, box (image coordinates), brightest mean, peak deviation.
    #[derive(Clone, Copy)]
    struct Comp {
        area: usize,
        box_: (usize, usize, usize, usize),
        max_mean: f32,
        peak_std: f32,
        /// The largest `std − max_motion_px · |∇ mean|` over its pixels: how much of its
        /// deviation motion cannot explain somewhere.
        unexplained: f32,
    }
    let mut comps = vec![
        Comp {
            area: 0,
            box_: (usize::MAX, usize::MAX, 0, 0),
            max_mean: 0.0,
            peak_std: 0.0,
            unexplained: f32::MIN
        };
        n_labels + 1
    ];
    for &i in &candidates {
        let (u, v) = (i % w, i / w);
        let l = labels.get_pixel((u - u0) as u32, (v - v0) as u32)[0] as usize;
        let c = &mut comps[l];
        c.area += 1;
        c.box_ = (
            c.box_.0.min(u),
            c.box_.1.min(v),
            c.box_.2.max(u),
            c.box_.3.max(v),
        );
        c.max_mean = c.max_mean.max(stats.mean_at(i));
        let sd = stats.std_at(i);
        c.peak_std = c.peak_std.max(sd);
        let m = |u: usize, v: usize| stats.mean_at(v * w + u);
        let gx = (m((u + 1).min(w - 1), v) - m(u.saturating_sub(1), v)) / 2.0;
        let gy = (m(u, (v + 1).min(h - 1)) - m(u, v.saturating_sub(1))) / 2.0;
        c.unexplained = c
            .unexplained
            .max(sd - options.max_motion_px * (gx * gx + gy * gy).sqrt());
    }
    let background = stats.background_mean();
    let floor = 2.0 * noise;
    let mut out = Vec::new();
    for c in comps.iter().skip(1) {
        if c.area < options.min_area_px || c.area > options.max_area_px {
            continue;
        }
        if c.max_mean < background + threshold {
            continue; // it varies, but it is not a light
        }
        if c.peak_std < options.min_peak_snr * threshold {
            continue; // it varies, but hardly more than a clipped highlight under flicker
        }
        // A moving edge: the mean image's gradient explains the deviation at every pixel.
        if c.unexplained <= 0.0 {
            continue;
        }
        // Weighted moments over the box grown by 2 px.
        let (bu0, bv0) = (c.box_.0.saturating_sub(2), c.box_.1.saturating_sub(2));
        let (bu1, bv1) = ((c.box_.2 + 2).min(w - 1), (c.box_.3 + 2).min(h - 1));
        let (mut sw, mut su, mut sv) = (0.0f64, 0.0f64, 0.0f64);
        let (mut suu, mut svv, mut suv) = (0.0f64, 0.0f64, 0.0f64);
        for v in bv0..=bv1 {
            for u in bu0..=bu1 {
                let wgt = (stats.std_at(v * w + u) - floor).max(0.0) as f64;
                let (x, y) = (u as f64, v as f64);
                sw += wgt;
                su += wgt * x;
                sv += wgt * y;
                suu += wgt * x * x;
                svv += wgt * y * y;
                suv += wgt * x * y;
            }
        }
        if sw <= 0.0 {
            continue;
        }
        let (cu, cv) = (su / sw, sv / sw);
        let (muu, mvv, muv) = (suu / sw - cu * cu, svv / sw - cv * cv, suv / sw - cu * cv);
        let tr = muu + mvv;
        let det = muu * mvv - muv * muv;
        let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(0.0));
        let roundness = if l1 > 0.0 { (l2 / l1).sqrt() } else { 1.0 };
        let snr = c.peak_std / threshold;
        let confidence = ((snr as f64 - 1.0) / 4.0).clamp(0.0, 1.0) * roundness;
        out.push(LedDetection {
            uv: Vector2::new(cu, cv),
            confidence,
            area_px: c.area,
            peak_std: c.peak_std as f64,
            roundness,
            threshold: threshold as f64,
        });
    }
    out.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    out
}
