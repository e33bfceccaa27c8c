//! Per-pixel mean and standard deviation of the cyan component over a burst (paper IV-B).
//!
//! The LEDs are cyan, so the signal is the sum of the green and blue planes, `c = G + B`
//! (0…510 for 8-bit frames). One streaming pass over the frames accumulates `Σc` (u16) and
//! `Σc²` (u32) per pixel — integer sums of at most 128 frames cannot overflow, and the loop is
//! simple enough for the compiler to vectorise. Mean and standard deviation are in grey levels
//! of `c`, i.e. of G + B.
//!
//! Room light that flickers (lamps on 50 Hz mains flicker at 100 Hz; at 15 FPS that aliases to
//! 5 Hz, a 3-frame period: exactly the LED's blink) scales every lit pixel of a frame by the
//! same factor, while the LED switches a few pixels on and off in its own pattern. So before
//! accumulating, each frame's gain is estimated from the still scene — the median over every
//! 4th pixel of every 4th row (those brighter than [`GAIN_MIN_LEVEL`]) of the frame's value over
//! the burst's mean there; the median ignores the LED, edges shaken by vibration and anything
//! crossing less than half the view — and divided out (but for saturated pixels, whose light
//! is unknown: a still highlight that clips in the bright frames would seem to blink). Where
//! no frame's gain is off by [`GAIN_TOLERANCE`] (steady light) the frames are summed as they
//! are.

use image::RgbImage;
use rayon::prelude::*;

use crate::error::{Error, Result};

/// Most frames in one burst (the u16 sums of `G + B` stay exact up to 128 frames).
pub const MAX_BURST_FRAMES: usize = 128;

/// Defines `$name`, which runs `$portable` compiled for AVX-512BW/VL or for AVX2 when the CPU
/// has them (checked at run time), and as it is otherwise. The loops below read bytes at a
/// stride of 3, which the compiler vectorises only with byte shuffles (SSSE3 and later),
/// absent from the baseline x86-64 target: the copies are about 4× faster here.
macro_rules! multiversion {
    ($(#[$doc:meta])* fn $name:ident($($arg:ident: $ty:ty),*) = $portable:ident) => {
        $(#[$doc])*
        fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512bw,avx512vl")]
                unsafe fn avx512($($arg: $ty),*) {
                    $portable($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) {
                    $portable($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512bw") && std::arch::is_x86_feature_detected!("avx512vl") {
                    // SAFETY: the CPU has AVX-512BW and AVX-512VL, checked just above.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $portable($($arg),*)
        }
    };
}

multiversion! {
    /// Adds one frame's `G + B` (interleaved RGB bytes) to the sums.
    fn accumulate(rgb: &[u8], sum: &mut [u16], sum_sq: &mut [u32]) = accumulate_portable
}

#[inline(always)]
fn accumulate_portable(rgb: &[u8], sum: &mut [u16], sum_sq: &mut [u32]) {
    for ((px, s), q) in rgb
        .chunks_exact(3)
        .zip(sum.iter_mut())
        .zip(sum_sq.iter_mut())
    {
        let c = px[1] as u16 + px[2] as u16;
        *s += c;
        *q += c as u32 * c as u32;
    }
}

multiversion! {
    /// Adds one frame's `G + B` times `scale` (rounded, at most 510; a pixel with G or B
    /// saturated as it is) to the sums.
    fn accumulate_scaled(rgb: &[u8], scale: f32, sum: &mut [u16], sum_sq: &mut [u32]) = accumulate_scaled_portable
}

#[inline(always)]
fn accumulate_scaled_portable(rgb: &[u8], scale: f32, sum: &mut [u16], sum_sq: &mut [u32]) {
    for ((px, s), q) in rgb
        .chunks_exact(3)
        .zip(sum.iter_mut())
        .zip(sum_sq.iter_mut())
    {
        // A saturated pixel's light is unknown: dividing it would invent a change where a
        // still highlight clips in the bright frames, so it is kept as it is. Clamped at 510
        // so that 128 frames' sums still fit a u16.
        let raw = px[1] as u16 + px[2] as u16;
        let scaled = ((px[1] as f32 + px[2] as f32) * scale + 0.5).min(510.0) as u16;
        let c = if px[1] == 255 || px[2] == 255 {
            raw
        } else {
            scaled
        };
        *s += c;
        *q += c as u32 * c as u32;
    }
}

multiversion! {
    /// Appends to `out` the indices (plus `offset`) of the pixels whose
    /// `n² · variance = n Σc² − (Σc)²` exceeds `limit` (integer arithmetic, so it vectorises).
    fn above(sum: &[u16], sum_sq: &[u32], n: u32, limit: u32, offset: usize, out: &mut Vec<usize>) = above_portable
}

#[inline(always)]
fn above_portable(
    sum: &[u16],
    sum_sq: &[u32],
    n: u32,
    limit: u32,
    offset: usize,
    out: &mut Vec<usize>,
) {
    // Blocks of 64 pixels: a branch-free "any above?" first, the indices only where needed.
    for (b, (s, q)) in sum.chunks(64).zip(sum_sq.chunks(64)).enumerate() {
        let any = s.iter().zip(q).fold(false, |acc, (&s, &q)| {
            acc | ((n * q).saturating_sub(s as u32 * s as u32) > limit)
        });
        if any {
            for (i, (&s, &q)) in s.iter().zip(q).enumerate() {
                if (n * q).saturating_sub(s as u32 * s as u32) > limit {
                    out.push(offset + b * 64 + i);
                }
            }
        }
    }
}

/// Grey levels of `G + B` by which a pixel of a frame may differ from the burst's first frame
/// (after the frame's gain and offset are fitted to it) and still count as the same view.
/// Sensor noise of a usable camera is far below (the twin's: about 5 grey levels RMS frame
/// to frame); the other camera's view of the twin's cell differs by more over 24–36 % of the
/// image, depending on the flicker's phase (32 % in steady light; tests/vision_cli.rs,
/// docs/findings.md).
pub const VIEW_CHANGE_DN: f64 = 24.0;

/// The fraction of the image over which a frame may differ from the first by more than
/// [`VIEW_CHANGE_DN`]: a blinking LED, edges shaken by vibration, a small passer-by stay far
/// below (frames of one of the twin's cameras: at most 0.15 %).
pub const VIEW_CHANGE_FRACTION: f64 = 0.25;

/// A burst counts as lit steadily, and is summed as it is, when every frame's gain is within
/// this of 1 (in the twin's steady light the estimate is 1 to the bit: tests/sim_twin.rs).
pub const GAIN_TOLERANCE: f64 = 0.005;

/// Pixels darker than this (grey levels of G + B, in the burst's mean) do not vote on a
/// frame's gain: their ratio is mostly noise.
pub const GAIN_MIN_LEVEL: f64 = 40.0;

/// `G + B` of every 4th pixel of every 4th row of a frame.
fn cyan_samples(f: &RgbImage) -> Vec<f64> {
    let (w, h) = f.dimensions();
    let raw = f.as_raw();
    (0..h)
        .step_by(4)
        .flat_map(|v| (0..w).step_by(4).map(move |u| (v * w + u) as usize))
        .map(|i| f64::from(raw[3 * i + 1]) + f64::from(raw[3 * i + 2]))
        .collect()
}

/// Each frame's gain against the burst's mean (see the module docs): the median ratio over
/// the samples brighter than [`GAIN_MIN_LEVEL`]; 1 where too few are.
fn frame_gains(samples: &[Vec<f64>]) -> Vec<f64> {
    let n = samples.len() as f64;
    let len = samples[0].len();
    let mean: Vec<f64> = (0..len)
        .map(|i| samples.iter().map(|s| s[i]).sum::<f64>() / n)
        .collect();
    let lit: Vec<usize> = (0..len).filter(|&i| mean[i] >= GAIN_MIN_LEVEL).collect();
    if lit.len() < 100 {
        return vec![1.0; samples.len()];
    }
    samples
        .iter()
        .map(|s| {
            let mut r: Vec<f64> = lit.iter().map(|&i| s[i] / mean[i]).collect();
            let mid = r.len() / 2;
            *r.select_nth_unstable_by(mid, f64::total_cmp).1
        })
        .collect()
}

/// Checks that every frame of a burst shows the view of its first frame: the frames of two
/// cameras interleaved, or a camera moved mid-burst, would make the whole image "blink".
/// Each frame is compared with the first on every 4th pixel of every 4th row, after a
/// least-squares gain and offset (so that a lamp's flicker or the camera's auto-exposure is
/// not a change of view).
fn check_one_view(samples: &[Vec<f64>]) -> Result<()> {
    let first = &samples[0];
    let n = first.len() as f64;
    let mean0 = first.iter().sum::<f64>() / n;
    let var0 = first.iter().map(|a| (a - mean0).powi(2)).sum::<f64>();
    for (k, c) in samples.iter().enumerate().skip(1) {
        let mean = c.iter().sum::<f64>() / n;
        let cov = first
            .iter()
            .zip(c)
            .map(|(a, b)| (a - mean0) * (b - mean))
            .sum::<f64>();
        // A flat first frame (no structure to compare): offset only.
        let gain = if var0 > 1e-9 { cov / var0 } else { 0.0 };
        let changed = first
            .iter()
            .zip(c)
            .filter(|(a, b)| (*b - (mean + gain * (*a - mean0))).abs() > VIEW_CHANGE_DN)
            .count() as f64
            / n;
        if changed > VIEW_CHANGE_FRACTION {
            return Err(Error::ViewChanged {
                frame: k + 1,
                changed_percent: changed * 100.0,
                dn: VIEW_CHANGE_DN,
            });
        }
    }
    Ok(())
}

/// Accumulated cyan statistics of a burst.
#[derive(Debug, Clone)]
pub struct BurstStats {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Number of frames accumulated.
    pub frames: usize,
    /// Each frame's room-light gain as estimated (see the module docs): divided out, unless
    /// every one is within [`GAIN_TOLERANCE`] of 1.
    pub gains: Vec<f64>,
    sum: Vec<u16>,
    sum_sq: Vec<u32>,
}

impl BurstStats {
    /// Accumulates a burst of RGB frames, all of one size, at least 2.
    pub fn from_frames(frames: &[&RgbImage]) -> Result<Self> {
        if frames.len() < 2 {
            return Err(Error::InvalidArgument {
                name: "burst".into(),
                message: format!(
                    "an LED burst needs at least 2 frames (about 10 for a blink of a third of the frame rate), got {}",
                    frames.len()
                ),
            });
        }
        if frames.len() > MAX_BURST_FRAMES {
            return Err(Error::InvalidArgument {
                name: "burst".into(),
                message: format!("at most {MAX_BURST_FRAMES} frames, got {}", frames.len()),
            });
        }
        let (w, h) = frames[0].dimensions();
        if w == 0 || h == 0 {
            return Err(Error::InvalidArgument {
                name: "burst".into(),
                message: "frame 1 is empty".into(),
            });
        }
        if let Some(i) = frames.iter().position(|f| f.dimensions() != (w, h)) {
            return Err(Error::InvalidArgument {
                name: "burst".into(),
                message: format!(
                    "frame {} is {}×{} but frame 1 is {w}×{h}",
                    i + 1,
                    frames[i].width(),
                    frames[i].height()
                ),
            });
        }
        let samples: Vec<Vec<f64>> = frames.iter().map(|f| cyan_samples(f)).collect();
        check_one_view(&samples)?;
        let gains = frame_gains(&samples);
        let steady = gains.iter().all(|g| (g - 1.0).abs() < GAIN_TOLERANCE);
        let n = (w * h) as usize;
        let mut sum = vec![0u16; n];
        let mut sum_sq = vec![0u32; n];
        // One band of rows per core; each band streams through every frame in turn (measured
        // faster than small cache-sized blocks, which interleave ten input streams).
        let row = w as usize;
        let band = (h as usize).div_ceil(rayon::current_num_threads().max(1)) * row;
        sum.par_chunks_mut(band)
            .zip(sum_sq.par_chunks_mut(band))
            .enumerate()
            .for_each(|(b, (s, q))| {
                let start = b * band;
                for (f, g) in frames.iter().zip(&gains) {
                    let rgb = &f.as_raw()[3 * start..3 * (start + s.len())];
                    if steady {
                        accumulate(rgb, s, q);
                    } else {
                        accumulate_scaled(rgb, (1.0 / g) as f32, s, q);
                    }
                }
            });
        Ok(BurstStats {
            width: w,
            height: h,
            frames: frames.len(),
            gains,
            sum,
            sum_sq,
        })
    }

    /// Mean of `G + B` at pixel index `i = v·width + u` (grey levels).
    #[inline]
    pub fn mean_at(&self, i: usize) -> f32 {
        self.sum[i] as f32 / self.frames as f32
    }

    /// Population variance of `G + B` at pixel index `i` (grey levels²).
    #[inline]
    pub fn variance_at(&self, i: usize) -> f32 {
        let n = self.frames as u64;
        let s = self.sum[i] as u64;
        let v = (n * self.sum_sq[i] as u64).saturating_sub(s * s);
        v as f32 / (n * n) as f32
    }

    /// Standard deviation of `G + B` at pixel index `i` (grey levels).
    #[inline]
    pub fn std_at(&self, i: usize) -> f32 {
        self.variance_at(i).sqrt()
    }

    /// Indices (`v·width + u`) of the pixels whose standard deviation exceeds `std` (grey
    /// levels of `G + B`), in increasing order.
    pub fn pixels_above(&self, std: f32) -> Vec<usize> {
        let n = self.frames as u32;
        let limit_f = (n as f32 * std).powi(2);
        let limit = if limit_f >= u32::MAX as f32 {
            u32::MAX
        } else {
            limit_f as u32
        };
        let chunk = 16 * self.width as usize;
        let parts: Vec<Vec<usize>> = self
            .sum
            .par_chunks(chunk)
            .zip(self.sum_sq.par_chunks(chunk))
            .enumerate()
            .map(|(b, (s, q))| {
                let mut out = Vec::new();
                above(s, q, n, limit, b * chunk, &mut out);
                out
            })
            .collect();
        parts.concat()
    }

    /// The median standard deviation over a regular sample of pixels: the sensor's temporal
    /// noise wherever nothing blinks (grey levels of `G + B`).
    pub fn noise_std(&self) -> f32 {
        let n = self.sum.len();
        let step = (n / 4096).max(1);
        let mut v: Vec<f32> = (0..n).step_by(step).map(|i| self.variance_at(i)).collect();
        let mid = v.len() / 2;
        let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        m.sqrt()
    }

    /// The median of the mean image over the same sample (grey levels of `G + B`).
    pub fn background_mean(&self) -> f32 {
        let n = self.sum.len();
        let step = (n / 4096).max(1);
        let mut v: Vec<u16> = (0..n).step_by(step).map(|i| self.sum[i]).collect();
        let mid = v.len() / 2;
        let (_, m, _) = v.select_nth_unstable(mid);
        *m as f32 / self.frames as f32
    }
}
