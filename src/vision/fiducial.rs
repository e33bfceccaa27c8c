//! Circular-fiducial detection (paper IV-C): white discs on the fixture.
//!
//! 1. **Bright candidates.** A 2×2-decimated scan of the grey image (`(R+G+B)/3`) gives the
//!    histogram; the threshold is Otsu's level of its upper half (pixels above the median),
//!    which separates white cues from a textured or mid-grey background that a plain Otsu
//!    would split, repeated on the bright class while that covers more than 3 % of the image
//!    (a lit table or a robot arm is brighter than the fixture, but not than the cues). Decimated pixels above it are binned on a 16-px grid; touching cells,
//!    labelled with `imageproc::region_labelling`, give regions of interest.
//! 2. **Two detectors agree.** In each region (cropped, so the cost does not grow with the
//!    image): bright connected components (imageproc) and outer contours
//!    (`imageproc::contours`, with a circle fitted to each). A hypothesis is a component whose
//!    centroid lies within 2 px of a circular contour's centre (the paper's rule).
//! 3. **Sub-pixel outline.** From the centre, 64 rays; along each (bilinear samples every
//!    0.5 px) the inside and outside levels are the medians near the centre and beyond the
//!    edge, and the edge is where the profile crosses their mean. A ray whose contrast is
//!    below 6 σ of the image noise is dropped. An ellipse is fitted to the edge points
//!    ([`fit_ellipse`]) — to all of them or to an arc that leaves out a bitten part of the rim,
//!    whichever most points lie on — then points farther than max(3 × 1.48 × median, 0.2 px)
//!    are dropped (occlusions, glints) and it is fitted again, until the kept set settles.
//! 4. **Confidence**, in [0, 1]: the paper's dip test (the intensity dips in each of 8
//!    directions, at edge distances that agree with their opposite within 15 %), the share
//!    of rays kept, the fit residual, the axis ratio, and the size against the other
//!    hypotheses (the cues are printed alike). The best three are the cues.
//!
//! **What the centre is.** The returned centre is the centre of the fitted image ellipse.
//! Under perspective the image of a disc's centre is not the centre of its image ellipse: they
//! differ by about `f (R/Z)² tan θ` px (disc radius R at depth Z, tilt θ) — 0.03 px for the
//! default cell's 10 mm cues at 1.2 m tilted 45° (f = 810 px). Callers that need the
//! projected centre correct for it with the camera model.
//!
//! Written by hand (imageproc lacks them): the decimated histogram scan, the ray sampling,
//! the dip test and the ellipse fit.

use super::components::label_components;
use image::{GrayImage, Luma, RgbImage};
use imageproc::contours::{find_contours, BorderType};
use nalgebra::Vector2;

use super::ellipse_fit::{fit_ellipse, EllipseFit};

/// Options of [`detect_fiducials`]. `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FiducialOptions {
    /// Smallest cue radius (px). Default 3.
    pub min_radius_px: f64,
    /// Largest cue radius (px). Default 60.
    pub max_radius_px: f64,
    /// How many cues to keep (the best by confidence). Default 3.
    pub max_cues: usize,
    /// Hypotheses below this confidence are dropped. Default 0.2.
    pub min_confidence: f64,
}

impl Default for FiducialOptions {
    fn default() -> Self {
        FiducialOptions {
            min_radius_px: 3.0,
            max_radius_px: 60.0,
            max_cues: 3,
            min_confidence: 0.2,
        }
    }
}

/// One detected cue.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FiducialDetection {
    /// Centre of the image ellipse in CS_i (px); see the module docs for its relation to the
    /// projected disc centre.
    pub uv: Vector2<f64>,
    /// Mean radius `√(major · minor)` (px).
    pub radius_px: f64,
    /// Semi-major and semi-minor axes (px).
    pub axes_px: (f64, f64),
    /// Angle of the major axis (rad, from +u towards +v).
    pub angle_rad: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// RMS distance of the kept edge points from the ellipse (px).
    pub fit_rms_px: f64,
    /// Directions (of 8) passing the dip test.
    pub dip_directions: usize,
}

const RAYS: usize = 64;
const CELL: usize = 16;

/// A grey `(R+G+B)/3` copy of a window of the frame, for fast bilinear sampling around one
/// cue (converted once instead of at every sample).
struct GreyPatch {
    u0: f64,
    v0: f64,
    w: usize,
    h: usize,
    data: Vec<f32>,
}

impl GreyPatch {
    /// The window of half-size `half` (px) around `c`, clipped to the image.
    fn around(img: &RgbImage, c: Vector2<f64>, half: f64) -> Self {
        let (iw, ih) = (img.width() as f64, img.height() as f64);
        let u0 = (c.x - half).floor().clamp(0.0, iw - 1.0);
        let v0 = (c.y - half).floor().clamp(0.0, ih - 1.0);
        let u1 = (c.x + half).ceil().clamp(0.0, iw - 1.0);
        let v1 = (c.y + half).ceil().clamp(0.0, ih - 1.0);
        let (w, h) = ((u1 - u0) as usize + 1, (v1 - v0) as usize + 1);
        let raw = img.as_raw();
        let stride = img.width() as usize * 3;
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            let row = &raw[(v0 as usize + y) * stride + u0 as usize * 3..][..3 * w];
            data.extend(
                row.chunks_exact(3)
                    .map(|p| (p[0] as f32 + p[1] as f32 + p[2] as f32) / 3.0),
            );
        }
        GreyPatch { u0, v0, w, h, data }
    }

    /// Bilinear grey level at image position (u, v) (px); `None` outside the window.
    #[inline]
    fn sample(&self, u: f64, v: f64) -> Option<f32> {
        let (x, y) = (u - self.u0, v - self.v0);
        if x < 0.0 || y < 0.0 || x > (self.w - 1) as f64 || y > (self.h - 1) as f64 {
            return None;
        }
        // x, y ≥ 0 here, so truncation is the floor (and no libm call on baseline x86-64).
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let d = &self.data;
        let top = d[y0 * self.w + x0] * (1.0 - fx) + d[y0 * self.w + x1] * fx;
        let bottom = d[y1 * self.w + x0] * (1.0 - fx) + d[y1 * self.w + x1] * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }
}

/// Otsu's threshold of a histogram restricted to bins `from..`.
fn otsu(hist: &[u32], from: usize) -> usize {
    let total: f64 = hist[from..].iter().map(|&x| x as f64).sum();
    let sum: f64 = hist[from..]
        .iter()
        .enumerate()
        .map(|(i, &x)| (i + from) as f64 * x as f64)
        .sum();
    let (mut w0, mut s0, mut best, mut level) = (0.0, 0.0, -1.0, from);
    for (i, &x) in hist.iter().enumerate().skip(from) {
        w0 += x as f64;
        s0 += i as f64 * x as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let (m0, m1) = (s0 / w0, (sum - s0) / w1);
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            level = i;
        }
    }
    level
}

/// Detects the fixture's circular cues in one frame; the best `max_cues`, most confident first.
pub fn detect_fiducials(img: &RgbImage, options: &FiducialOptions) -> Vec<FiducialDetection> {
    let (w, h) = img.dimensions();
    if w < 8 || h < 8 {
        return Vec::new();
    }
    // 1. Decimated histogram, two-stage Otsu, and the noise level (median absolute
    //    difference of horizontal neighbours, ≈ 1.13 σ√2 for Gaussian noise on smooth areas).
    // Grey here is the integer sum R + G + B (0..765), kept for the second pass.
    let mut hist = vec![0u32; 766];
    let (dw, dh) = ((w as usize).div_ceil(2), (h as usize).div_ceil(2));
    let mut dec = vec![0u16; dw * dh];
    let raw = img.as_raw();
    let stride = 3 * w as usize;
    for (y, v) in (0..h as usize).step_by(2).enumerate() {
        let row = &raw[v * stride..][..stride];
        for (x, p) in row
            .chunks_exact(6)
            .map(|p| p[0] as u16 + p[1] as u16 + p[2] as u16)
            .enumerate()
        {
            dec[y * dw + x] = p;
            hist[p as usize] += 1;
        }
    }
    // Noise: median absolute difference of horizontally adjacent pixels on every 16th row
    // (≈ 1.13 · σ√2 for Gaussian noise where the image is smooth), in grey levels.
    let mut diffs = Vec::with_capacity(w as usize * (h as usize / 16));
    for v in (0..h as usize).step_by(16) {
        let row = &raw[v * stride..][..stride];
        let g: Vec<i32> = row
            .chunks_exact(3)
            .map(|p| p[0] as i32 + p[1] as i32 + p[2] as i32)
            .collect();
        diffs.extend(g.windows(2).map(|x| (x[0] - x[1]).unsigned_abs()));
    }
    let count: u32 = hist.iter().sum();
    let mut acc = 0;
    let median = hist
        .iter()
        .position(|&x| {
            acc += x;
            acc * 2 >= count
        })
        .unwrap_or(0);
    // Otsu on the upper half, then again on the bright class while it covers more than 3 % of
    // the image: white cues are the brightest compact things; a lit table, a robot arm or a
    // wall are brighter than the plate but not than the cues.
    let mut level_sum = otsu(&hist, median);
    for _ in 0..6 {
        let above: u32 = hist[level_sum + 1..].iter().sum();
        if (above as f64) <= 0.03 * count as f64 || level_sum + 2 >= hist.len() {
            break;
        }
        level_sum = otsu(&hist, level_sum + 1);
    }
    let mid = diffs.len() / 2;
    let noise = if diffs.is_empty() {
        1.0
    } else {
        *diffs.select_nth_unstable(mid).1 as f32 / 3.0 / (1.13 * std::f32::consts::SQRT_2)
    };
    let min_contrast = (6.0 * noise).max(10.0);

    // Coarse grid of cells holding bright samples, labelled into regions.
    let (gw, gh) = ((w as usize).div_ceil(CELL), (h as usize).div_ceil(CELL));
    let mut grid = GrayImage::new(gw as u32, gh as u32);
    for (i, &g) in dec.iter().enumerate() {
        if g as usize > level_sum {
            let (u, v) = (2 * (i % dw), 2 * (i / dw));
            grid.put_pixel((u / CELL) as u32, (v / CELL) as u32, Luma([255]));
        }
    }
    let cells = label_components(&grid, 0);
    let n_regions = cells.pixels().map(|p| p[0]).max().unwrap_or(0) as usize;
    let mut boxes = vec![(usize::MAX, usize::MAX, 0usize, 0usize); n_regions + 1];
    for (x, y, p) in cells.enumerate_pixels() {
        let l = p[0] as usize;
        if l > 0 {
            let b = &mut boxes[l];
            *b = (
                b.0.min(x as usize),
                b.1.min(y as usize),
                b.2.max(x as usize),
                b.3.max(y as usize),
            );
        }
    }

    let mut hyps: Vec<FiducialDetection> = Vec::new();
    for b in boxes.iter().skip(1) {
        // Crop with one cell of margin.
        let u0 = (b.0.saturating_sub(1) * CELL) as u32;
        let v0 = (b.1.saturating_sub(1) * CELL) as u32;
        let u1 = (((b.2 + 2) * CELL) as u32).min(w);
        let v1 = (((b.3 + 2) * CELL) as u32).min(h);
        let (cw, ch) = (u1 - u0, v1 - v0);
        // A large region (cues next to a bright part or the arm, joined through the grid) is
        // processed like any other: its blobs are labelled separately below.
        let mut bits = Vec::with_capacity((cw * ch) as usize);
        for y in v0..v1 {
            let row = &raw[y as usize * stride + 3 * u0 as usize..][..3 * cw as usize];
            bits.extend(row.chunks_exact(3).map(|p| {
                if p[0] as usize + p[1] as usize + p[2] as usize > level_sum {
                    255u8
                } else {
                    0
                }
            }));
        }
        let mask = GrayImage::from_raw(cw, ch, bits).expect("cw × ch bytes");
        hyps.extend(hypotheses_in(img, &mask, (u0, v0), min_contrast, options));
    }

    // Duplicates (overlapping crops find a blob twice) and hopeless hypotheses go first, so
    // that they cannot sway the size consistency below.
    hyps.retain(|d| d.confidence >= options.min_confidence);
    hyps.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    let mut unique: Vec<FiducialDetection> = Vec::with_capacity(hyps.len());
    for d in hyps {
        if !unique.iter().any(|u| (u.uv - d.uv).norm() < 1.0) {
            unique.push(d);
        }
    }
    let mut hyps = unique;
    // Size consistency: the cues are printed alike.
    if hyps.len() >= 3 {
        let mut radii: Vec<f64> = hyps.iter().map(|d| d.radius_px).collect();
        radii.sort_by(|a, b| a.total_cmp(b));
        let median_r = radii[radii.len() / 2];
        for d in &mut hyps {
            // ±20 % (depth differences across the fixture) costs a quarter; 2× rejects.
            let q = (d.radius_px / median_r).ln() / 0.35;
            d.confidence *= (-q * q).exp();
        }
    }
    hyps.retain(|d| d.confidence >= options.min_confidence);
    hyps.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    hyps.truncate(options.max_cues);
    hyps
}

/// Hypotheses in one cropped region (`offset` = the crop's top-left pixel in the image).
fn hypotheses_in(
    img: &RgbImage,
    mask: &GrayImage,
    offset: (u32, u32),
    min_contrast: f32,
    options: &FiducialOptions,
) -> Vec<FiducialDetection> {
    let (ou, ov) = (offset.0 as f64, offset.1 as f64);
    // Bright components: area and centroid.
    let labels = label_components(mask, 0);
    let n = labels.pixels().map(|p| p[0]).max().unwrap_or(0) as usize;
    let mut stats = vec![(0usize, 0.0f64, 0.0f64); n + 1];
    for (x, y, p) in labels.enumerate_pixels() {
        let s = &mut stats[p[0] as usize];
        s.0 += 1;
        s.1 += x as f64;
        s.2 += y as f64;
    }
    let min_area = (std::f64::consts::PI * options.min_radius_px.powi(2) * 0.5) as usize;
    let max_area = (std::f64::consts::PI * options.max_radius_px.powi(2) * 1.5) as usize;
    let centroids: Vec<(usize, Vector2<f64>)> = stats
        .iter()
        .skip(1)
        .filter(|s| s.0 >= min_area.max(4) && s.0 <= max_area)
        .map(|s| (s.0, Vector2::new(s.1 / s.0 as f64, s.2 / s.0 as f64)))
        .collect();
    if centroids.is_empty() {
        return Vec::new();
    }
    // Circular contours: outer borders with a circle fitted (algebraic, Kåsa).
    let mut out = Vec::new();
    for c in find_contours::<i32>(mask) {
        if c.border_type != BorderType::Outer || c.points.len() < 8 {
            continue;
        }
        let pts: Vec<Vector2<f64>> = c
            .points
            .iter()
            .map(|p| Vector2::new(p.x as f64, p.y as f64))
            .collect();
        let Some((centre, radius)) = fit_circle(&pts) else {
            continue;
        };
        if radius < options.min_radius_px * 0.7 || radius > options.max_radius_px * 1.3 {
            continue;
        }
        let Some(&(area, cc)) = centroids.iter().find(|(_, cc)| (cc - centre).norm() < 2.0) else {
            continue;
        };
        // Contour roundness: area against the fitted circle's.
        let fill = area as f64 / (std::f64::consts::PI * radius * radius);
        if !(0.5..1.6).contains(&fill) {
            continue;
        }
        let start = Vector2::new(cc.x + ou, cc.y + ov);
        // Duplicates (from this region or an overlapping one) are removed by the caller.
        out.extend(refine(img, start, radius, min_contrast, options));
    }
    out
}

/// Kåsa's algebraic circle fit: centre and radius.
fn fit_circle(pts: &[Vector2<f64>]) -> Option<(Vector2<f64>, f64)> {
    let m = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
    let mut ata = nalgebra::Matrix3::zeros();
    let mut atb = nalgebra::Vector3::zeros();
    for p in pts {
        let q = p - m;
        let row = nalgebra::Vector3::new(q.x, q.y, 1.0);
        ata += row * row.transpose();
        atb += row * q.norm_squared();
    }
    let s = ata.lu().solve(&atb)?;
    let c = Vector2::new(s[0] / 2.0, s[1] / 2.0);
    let r2 = s[2] + c.norm_squared();
    (r2 > 0.0).then(|| (c + m, r2.sqrt()))
}

/// The edge along one ray from `c` in direction `dir`: distance (px) and contrast.
fn ray_edge(
    patch: &GreyPatch,
    c: Vector2<f64>,
    dir: Vector2<f64>,
    r_guess: f64,
) -> Option<(f64, f32)> {
    let step = 0.5;
    let r_max = 2.0 * r_guess + 3.0;
    let n = (r_max / step) as usize;
    let mut prof = Vec::with_capacity(n);
    for k in 0..n {
        let p = c + dir * (k as f64 * step);
        prof.push(patch.sample(p.x, p.y)?);
    }
    // Medians in a stack buffer: this runs for every ray.
    let median = |s: &[f32]| -> Option<f32> {
        if s.is_empty() {
            return None;
        }
        let mut buf = [0f32; 128];
        let n = s.len().min(buf.len());
        buf[..n].copy_from_slice(&s[..n]);
        let m = n / 2;
        Some(*buf[..n].select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1)
    };
    let k_in = ((0.5 * r_guess / step) as usize).max(1);
    let (k_out0, k_out1) = (
        ((1.4 * r_guess + 1.5) / step) as usize,
        ((1.9 * r_guess + 2.5) / step) as usize,
    );
    let inside = median(&prof[..k_in.min(n)])?;
    let outside = median(&prof[k_out0.min(n)..k_out1.min(n)])?;
    let half = (inside + outside) / 2.0;
    let contrast = inside - outside;
    for k in k_in.saturating_sub(1)..k_out0.min(n - 1) {
        let (a, b) = (prof[k], prof[k + 1]);
        if a >= half && b < half {
            let t = (a - half) / (a - b);
            return Some(((k as f64 + t as f64) * step, contrast));
        }
    }
    None
}

/// Edge points within this of an ellipse (px) count as on it, when fits are compared.
const INLIER_PX: f64 = 0.3;

/// The ellipse the outline's rim lies on: the fit of all points, or of the points of one of
/// the arcs that leave out a contiguous part of it ([`GAPS_SIXTEENTHS`], from [`WINDOWS`]
/// places around it) — whichever scores best (ties: the fit of all), refitted to its points
/// within [`INLIER_PX`]. An occlusion takes a contiguous bite out of a cue's rim (a drop of
/// glue, dust, a passer-by's edge: each darker than the white print), whose edge points lie
/// inside the true ellipse and pull a fit of all of them inwards; the arc that leaves the
/// bite out fits the rim alone, and every rim point is on it. So a fit scores the points on it
/// less those clearly outside it: a bite cannot put a point outside the rim, and a fit too
/// small or off-centre leaves rim points there. A clean outline keeps the fit of all its
/// points.
///
/// (Tried before: RANSAC over 5-point fits, one point from each fifth of the outline, and one
/// from each of 5 of 8 sectors; at a cue radius of 4–5 px the 5-point fits were too noisy to
/// tell the rim from a bite, and a glue drop over 18 % of the rim moved the centre by up to
/// 0.98 and 0.66 px. Arcs leaving out 3/16 alone: a cue seen steeply, whose rays from the
/// centre meet the drop over a third of the outline, 1.2 px off. The points on a fit alone as
/// the score: on Bayer frames of that cue (6 × 3.5 px), a fit 1 px off with 15 rim points
/// outside it had two points more on it than the right one, which has none outside.)
fn consensus_ellipse(pts: &[Vector2<f64>]) -> Option<EllipseFit> {
    let n = pts.len();
    let inliers = |f: &EllipseFit| {
        pts.iter()
            .filter(|p| f.distance(p).abs() < INLIER_PX)
            .count()
    };
    // Positive distances are outside the ellipse (the conic is normalised to a + c = 1).
    let score = |f: &EllipseFit| {
        let outside = pts.iter().filter(|p| f.distance(p) >= INLIER_PX).count();
        inliers(f) as i64 - outside as i64
    };
    let mut best = fit_ellipse(pts).map(|f| (score(&f), f));
    for sixteenths in GAPS_SIXTEENTHS {
        let gap = (sixteenths * n).div_ceil(16);
        if n < 2 * gap + 5 {
            continue;
        }
        for w in 0..WINDOWS {
            let start = w * n / WINDOWS;
            let arc: Vec<Vector2<f64>> = (gap..n).map(|k| pts[(start + k) % n]).collect();
            if let Some(f) = fit_ellipse(&arc) {
                let s = score(&f);
                if best.as_ref().is_none_or(|(b, _)| s > *b) {
                    best = Some((s, f));
                }
            }
        }
    }
    let (_, f) = best?;
    let count = inliers(&f);
    if count < 5 || count == n {
        return Some(f);
    }
    let on: Vec<Vector2<f64>> = pts
        .iter()
        .filter(|p| f.distance(p).abs() < INLIER_PX)
        .copied()
        .collect();
    fit_ellipse(&on).or(Some(f))
}

/// Where the arcs of [`consensus_ellipse`] start: this many places around the outline.
const WINDOWS: usize = 16;

/// How much of the outline an arc of [`consensus_ellipse`] leaves out (sixteenths: 68° and
/// 135° of a cue's rim).
const GAPS_SIXTEENTHS: [usize; 2] = [3, 6];

/// Sub-pixel outline, robust ellipse fit, dip test and confidence from a start centre.
fn refine(
    img: &RgbImage,
    start: Vector2<f64>,
    r0: f64,
    min_contrast: f32,
    options: &FiducialOptions,
) -> Option<FiducialDetection> {
    let mut centre = start;
    let mut radius = r0;
    let mut result: Option<(EllipseFit, usize, f64)> = None;
    // Rays reach 2r + 3 px; the window allows for the centre moving by r/2 + 2 px.
    let patch = GreyPatch::around(img, start, 2.6 * r0 + 8.0);
    // Two passes: a coarse one (32 rays) from the blob's centroid, then 64 rays from the
    // fitted centre, where they cross the outline square-on.
    for rays in [RAYS / 2, RAYS] {
        let mut pts = Vec::with_capacity(rays);
        for k in 0..rays {
            let th = 2.0 * std::f64::consts::PI * k as f64 / rays as f64;
            let dir = Vector2::new(th.cos(), th.sin());
            if let Some((r, contrast)) = ray_edge(&patch, centre, dir, radius) {
                if contrast >= min_contrast {
                    pts.push(centre + dir * r);
                }
            }
        }
        if pts.len() < rays / 4 {
            return None;
        }
        // A consensus start, then iterative trimming: refit, measure every point, keep those
        // within 3 robust σ (1.4826 × median |residual|, at least 0.2 px), until the kept set
        // stops changing.
        let mut fit = consensus_ellipse(&pts)?;
        let mut kept: Vec<Vector2<f64>> = pts.clone();
        for _ in 0..6 {
            let res: Vec<f64> = pts.iter().map(|p| fit.distance(p).abs()).collect();
            let mut sorted = res.clone();
            sorted.sort_by(|a, b| a.total_cmp(b));
            let cut = (3.0 * 1.4826 * sorted[sorted.len() / 2]).max(0.2);
            let next: Vec<Vector2<f64>> = pts
                .iter()
                .zip(&res)
                .filter(|(_, e)| **e <= cut)
                .map(|(p, _)| *p)
                .collect();
            if next.len() < rays / 4 {
                return None;
            }
            let same = next.len() == kept.len();
            kept = next;
            fit = fit_ellipse(&kept)?;
            if same {
                break;
            }
        }
        let d: Vec<f64> = kept.iter().map(|p| fit.distance(p)).collect();
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        centre = fit.centre;
        radius = (fit.major * fit.minor).sqrt();
        result = Some((fit, kept.len(), rms));
    }
    let (fit, kept, rms) = result?;
    if radius < options.min_radius_px
        || radius > options.max_radius_px
        || (fit.centre - start).norm() > 0.5 * r0 + 2.0
    {
        return None;
    }
    // The paper's dip test in 8 directions, centred: opposite edges at matching distances.
    let mut edges = [None; 8];
    for (k, e) in edges.iter_mut().enumerate() {
        let th = std::f64::consts::FRAC_PI_4 * k as f64;
        let dir = Vector2::new(th.cos(), th.sin());
        *e = ray_edge(&patch, centre, dir, radius)
            .filter(|(_, c)| *c >= min_contrast)
            .map(|(r, _)| r);
    }
    let dips = (0..8)
        .filter(|&k| match (edges[k], edges[(k + 4) % 8]) {
            (Some(a), Some(b)) => (a - b).abs() <= 0.15 * a.max(b),
            _ => false,
        })
        .count();
    let share = kept as f64 / RAYS as f64;
    let fit_term = (-(rms / 0.3).powi(2)).exp();
    let shape = ((fit.minor / fit.major - 0.3) / 0.4).clamp(0.0, 1.0);
    let confidence = (dips as f64 / 8.0) * share * fit_term * shape;
    Some(FiducialDetection {
        uv: fit.centre,
        radius_px: radius,
        axes_px: (fit.major, fit.minor),
        angle_rad: fit.angle,
        confidence,
        fit_rms_px: rms,
        dip_directions: dips,
    })
}
