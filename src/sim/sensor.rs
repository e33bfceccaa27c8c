//! The image sensor of the twin: a burst of frames from two noise-free renders (LED on, LED
//! off) of one camera.
//!
//! Per frame `k` of a burst:
//! - **blink**: the LED's square wave (period `P` frames, duty `d`, random phase φ, not
//!   synchronised with the camera) is integrated over the frame's exposure (the whole frame
//!   time), giving an on-fraction `f_k`; the signal is `off + f_k (on − off)`;
//! - **vibration** of the support moves the image by `A (sin(2π f t_k + φx), sin(2π f t_k + φy))`
//!   plus a drift offset (px), applied by bilinear resampling;
//! - **noise**: Gaussian with `σ² = read² + shot · signal` (grey levels), then rounding and
//!   saturation at `saturation_dn`;
//! - **a passer-by** ([`super::PasserBySpec`]), when one crosses during the burst: a dark disc
//!   moving across the image hides what is behind it (its own light lit by the room's);
//! - **Bayer** (`sensor.bayer`): each pixel keeps only its RGGB site's channel (noise drawn for
//!   it alone), and the frame is demosaiced bilinearly ([`crate::vision::demosaic_bilinear`]),
//!   as a one-chip colour camera delivers it.
//!
//! Gaussian draws come from a table of 65 536 standard normals indexed by a xorshift
//! generator seeded per frame: about 1 ns per draw (the twin needs ~9 million per stereo
//! burst) and deterministic for a seed.

use image::RgbImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::scene::Scene;
use crate::engine::PixelWindow;
use crate::vision::{demosaic_bilinear, site_channel};

/// A linear RGB image in grey levels (0..255 scale, unclipped), row-major, 3 floats a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearImage {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// `3 · width · height` values.
    pub data: Vec<f32>,
}

impl LinearImage {
    /// The image in 8-bit grey levels: each value clamped to 0..255 and rounded (half up).
    pub fn to_rgb8(&self) -> RgbImage {
        let mut out = RgbImage::new(self.width, self.height);
        for (o, x) in out.iter_mut().zip(&self.data) {
            *o = (x.clamp(0.0, 255.0) + 0.5) as u8;
        }
        out
    }
}

fn normal_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(0x7EAC_4E55);
        (0..65536)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect()
    })
}

pub use crate::vision::on_fraction;

/// Per-burst random draws (from the caller's seed): blink phase, vibration phases, noise seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BurstDraw {
    /// Blink phase (frames).
    pub blink_phase_frames: f64,
    /// Vibration phases (rad) for u and v.
    pub vibration_phase_rad: (f64, f64),
    /// Start time of the burst (s), for the vibration.
    pub start_s: f64,
    /// Drift offset (px) for this burst.
    pub drift_px: (f64, f64),
    /// Seed of the noise generator.
    pub noise_seed: u64,
    /// Someone crossing the view during this burst, if anyone ([`super::PasserBySpec`]).
    pub passer_by: Option<super::Crossing>,
}

/// Composes a burst of frames from the LED-off image of one camera and its LED-on images, one
/// per LED of the tool (each with only that LED lit, in the design's order; each blinks with
/// its own code, [`Scene::led_blinks`], at the burst's one phase). Frames are made in
/// parallel, each with its own noise stream (`noise_seed + k`), so the result does not depend
/// on the number of threads.
pub fn compose_burst(
    off: &LinearImage,
    on: &[LinearImage],
    scene: &Scene,
    fps: f64,
    draw: &BurstDraw,
) -> Vec<RgbImage> {
    let window = PixelWindow::full(off.width, off.height);
    compose_burst_in(off, on, scene, fps, draw, &window)
}

/// [`compose_burst`] read out in `window` only (an area-of-interest readout; it must lie in
/// the images): frames of the window's size whose every pixel gets the light, blink,
/// vibration and passer-by of the same pixel of a whole frame; its noise draws are the
/// window's own stream (a whole frame's draws in the same order when `window` is the whole
/// image, so that case is [`compose_burst`] to the bit). A Bayer window's corner is on an
/// even column and row, so its sites are the whole sensor's
/// ([`PixelWindow::around`] keeps it so); an odd corner grows to the even one before it
/// ([`PixelWindow::with_even_corner`]).
pub fn compose_burst_in(
    off: &LinearImage,
    on: &[LinearImage],
    scene: &Scene,
    fps: f64,
    draw: &BurstDraw,
    window: &PixelWindow,
) -> Vec<RgbImage> {
    let (lighting, led, sensor, vibration) =
        (&scene.lighting, &scene.led, &scene.sensor, &scene.vibration);
    use rayon::prelude::*;
    let (w, h) = (off.width as usize, off.height as usize);
    // The window's columns wu0..wu1 and rows wv0..wv1, inside the image.
    let window = if sensor.bayer {
        window.with_even_corner()
    } else {
        *window
    };
    let wu0 = (window.u0 as usize).min(w.saturating_sub(1));
    let wv0 = (window.v0 as usize).min(h.saturating_sub(1));
    let wu1 = (window.u0 as usize + window.width as usize).clamp(wu0 + 1, w);
    let wv1 = (window.v0 as usize + window.height as usize).clamp(wv0 + 1, h);
    let ww = wu1 - wu0;
    // Each LED's light: non-zero only in a small box; kept as a sparse difference. Only the
    // part the window's pixels can sample (the vibration moves the taps by ≤ 2 px) counts.
    let (su0, sv0) = (wu0.saturating_sub(3), wv0.saturating_sub(3));
    let (su1, sv1) = ((wu1 + 3).min(w), (wv1 + 3).min(h));
    let lit_box = |on: &LinearImage| {
        let (mut u0, mut v0, mut u1, mut v1) = (w, h, 0usize, 0usize);
        for v in sv0..sv1 {
            let row = 3 * v * w;
            let (a_row, b_row) = (
                &off.data[row + 3 * su0..row + 3 * su1],
                &on.data[row + 3 * su0..row + 3 * su1],
            );
            for (j, (a, b)) in a_row.chunks_exact(3).zip(b_row.chunks_exact(3)).enumerate() {
                if a.iter().zip(b).any(|(x, y)| (x - y).abs() > 0.25) {
                    let u = su0 + j;
                    u0 = u0.min(u);
                    v0 = v0.min(v);
                    u1 = u1.max(u);
                    v1 = v1.max(v);
                }
            }
        }
        (u0 <= u1).then_some((u0, v0, u1, v1))
    };
    let boxes: Vec<Option<(usize, usize, usize, usize)>> = on.iter().map(lit_box).collect();
    let blinks = if on.len() > 1 {
        scene.led_blinks()
    } else {
        vec![crate::vision::BlinkCode {
            period_frames: led.period_frames,
            duty: led.duty,
        }]
    };
    let read2 = (sensor.read_noise_dn * sensor.read_noise_dn) as f32;
    let shot = sensor.shot_noise_dn2_per_dn as f32;
    let sat = sensor.saturation_dn as f32;
    (0..led.burst_frames)
        .into_par_iter()
        .map(|k| {
            let table = normal_table();
            let mut state = draw
                .noise_seed
                .wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k as u64 + 1))
                | 1;
            let mut gauss = move || {
                // xorshift64*
                state ^= state >> 12;
                state ^= state << 25;
                state ^= state >> 27;
                table[(state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 48) as usize]
            };
            let fs: Vec<f32> = blinks
                .iter()
                .map(|b| {
                    on_fraction(k as f64, b.period_frames, b.duty, draw.blink_phase_frames) as f32
                })
                .collect();
            let t = draw.start_s + k as f64 / fps;
            // The room light (everything but the LED's own light) at this frame.
            let g = lighting.room_gain(t) as f32;
            let w2 = 2.0 * std::f64::consts::PI * vibration.frequency_hz * t;
            let du =
                vibration.amplitude_px * (w2 + draw.vibration_phase_rad.0).sin() + draw.drift_px.0;
            let dv =
                vibration.amplitude_px * (w2 + draw.vibration_phase_rad.1).sin() + draw.drift_px.1;
            // The scene moves by (du, dv) in the image: sensor pixel (u, v) sees (u − du, v − dv).
            let (iu, fu) = ((-du).floor() as isize, (-du - (-du).floor()) as f32);
            let (iv, fv) = ((-dv).floor() as isize, (-dv - (-dv).floor()) as f32);
            let clampi = |x: isize, n: usize| x.clamp(0, n as isize - 1) as usize;
            // Taps of the window's columns (xs[u − wu0]).
            let xs: Vec<(usize, usize)> = (wu0..wu1)
                .map(|u| {
                    (
                        3 * clampi(u as isize + iu, w),
                        3 * clampi(u as isize + iu + 1, w),
                    )
                })
                .collect();
            let (wa, wb, wc, wd) = (
                (1.0 - fu) * (1.0 - fv),
                fu * (1.0 - fv),
                (1.0 - fu) * fv,
                fu * fv,
            );
            // A Bayer sensor samples one channel per pixel (its site's): the frame is that
            // mosaic, demosaiced; a colour sensor samples all three.
            let channels = if sensor.bayer { 1 } else { 3 };
            let mut raw = vec![0u8; channels * ww * (wv1 - wv0)];
            let crossing = draw
                .passer_by
                .map(|c| (c, c.centre_px(k, led.burst_frames, w, h)));
            // Per row, in passes over plain slices (no per-pixel branching): the room's light
            // on the still scene everywhere, the LED's light in its box, the passer-by where
            // they are, then noise — each pixel's arithmetic and its draws in pixel order as
            // one loop would make them.
            let mut signal = vec![0f32; channels * ww];
            let (mut sigma, mut normals) = (signal.clone(), signal.clone());
            let mut interp = vec![0f32; 3 * ww];
            let site_of = |u: usize, v: usize| if sensor.bayer { site_channel(u, v) } else { 0 };
            for v in wv0..wv1 {
                let r0 = 3 * w * clampi(v as isize + iv, h);
                let r1 = 3 * w * clampi(v as isize + iv + 1, h);
                let (off0, off1) = (&off.data[r0..r0 + 3 * w], &off.data[r1..r1 + 3 * w]);
                let tap = |d0: &[f32], d1: &[f32], x0: usize, x1: usize, c: usize| {
                    wa * d0[x0 + c] + wb * d0[x1 + c] + wc * d1[x0 + c] + wd * d1[x1 + c]
                };
                // Columns whose taps need no clamping read two neighbouring pixels of two
                // rows: plain zipped slices. The few at the borders go through `xs`.
                let (ua, ub) = (
                    (-iu).clamp(wu0 as isize, wu1 as isize) as usize,
                    (w as isize - 1 - iu).clamp(wu0 as isize, wu1 as isize) as usize,
                );
                let (ua, ub) = (ua.min(ub), ub);
                for u in (wu0..ua).chain(ub..wu1) {
                    let (x0, x1) = xs[u - wu0];
                    let site = site_of(u, v);
                    for k in 0..channels {
                        signal[channels * (u - wu0) + k] = g * tap(off0, off1, x0, x1, site + k);
                    }
                }
                if ub > ua {
                    // All three channels of the run, as contiguous slices (this vectorises),
                    // then each pixel's own channel.
                    let x0 = 3 * (ua as isize + iu) as usize;
                    let n = 3 * (ub - ua);
                    let run = &mut interp[..n];
                    let taps = off0[x0..x0 + n]
                        .iter()
                        .zip(&off0[x0 + 3..x0 + 3 + n])
                        .zip(&off1[x0..x0 + n])
                        .zip(&off1[x0 + 3..x0 + 3 + n]);
                    for (o, (((a, b), c), d)) in run.iter_mut().zip(taps) {
                        *o = g * (wa * a + wb * b + wc * c + wd * d);
                    }
                    if channels == 3 {
                        signal[3 * (ua - wu0)..3 * (ub - wu0)].copy_from_slice(run);
                    } else {
                        for (j, (o, px)) in signal[ua - wu0..ub - wu0]
                            .iter_mut()
                            .zip(run.chunks_exact(3))
                            .enumerate()
                        {
                            *o = px[site_of(ua + j, v).min(2)];
                        }
                    }
                }
                // Each LED's light where it is lit, added to the room's (the sum is the
                // room's light with every LED at its own on-fraction).
                for ((on, lit), &f) in on.iter().zip(&boxes).zip(&fs) {
                    let Some((u0, v0, u1, v1)) = *lit else {
                        continue;
                    };
                    if v + 2 < v0 || v > v1 + 2 {
                        continue;
                    }
                    let (on0, on1) = (&on.data[r0..r0 + 3 * w], &on.data[r1..r1 + 3 * w]);
                    let us = u0.saturating_sub(2).max(wu0)..(u1 + 3).min(wu1);
                    for u in us {
                        let (x0, x1) = xs[u - wu0];
                        let site = site_of(u, v);
                        for k in 0..channels {
                            let c = site + k;
                            let a = tap(off0, off1, x0, x1, c);
                            signal[channels * (u - wu0) + k] += f * (tap(on0, on1, x0, x1, c) - a);
                        }
                    }
                }
                // Someone crossing the view hides what is behind them (their centre this frame).
                if let Some((c, at)) =
                    crossing.filter(|(c, at)| (v as f64 - at.1).abs() <= c.radius_px + 1.0)
                {
                    let dn = c.dn as f32;
                    for (j, px) in signal.chunks_exact_mut(channels).enumerate() {
                        let cover = c.coverage(at, wu0 + j, v);
                        if cover > 0.0 {
                            for o in px.iter_mut() {
                                *o = cover * dn * g + (1.0 - cover) * *o;
                            }
                        }
                    }
                }
                // Noise: the spreads and the final values vectorise; the draws are a chain.
                for (sg, &x) in sigma.iter_mut().zip(&signal) {
                    *sg = (read2 + shot * x.max(0.0)).sqrt();
                }
                for z in normals.iter_mut() {
                    *z = gauss();
                }
                let row = v - wv0;
                let out = &mut raw[channels * row * ww..channels * (row + 1) * ww];
                for (((o, &x), &sg), &z) in out.iter_mut().zip(&signal).zip(&sigma).zip(&normals) {
                    // Round half up after clamping (no libm call on baseline x86-64).
                    *o = ((x + sg * z).clamp(0.0, sat) + 0.5) as u8;
                }
            }
            let (ow, oh) = (ww as u32, (wv1 - wv0) as u32);
            if sensor.bayer {
                demosaic_bilinear(&raw, ow, oh)
            } else {
                RgbImage::from_raw(ow, oh, raw).expect("window × 3 samples")
            }
        })
        .collect()
}
