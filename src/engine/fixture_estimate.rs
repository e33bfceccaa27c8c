//! Detection (paper section III-C) and Algorithm 1's `estimate3DPose`: the cues found in
//! every camera, put in correspondence and labelled, triangulated with the current models,
//! and the fixture pose `bf_from_pf` fitted to the cues' designed positions in PF.
//!
//! The paper's fixture has three cues; a design may have up to six ([`MAX_CUES`]), which
//! average the stereo depth noise that the fixture estimate carries into every target.
//!
//! Three choices beyond the paper, each for precision or robustness:
//! - Correspondence and labels come from geometry: of all ways to pair the detections of two
//!   cameras (the first two that see every cue) and to label the pairs as the design's cues,
//!   the one whose triangulated points have the smallest reprojection residual and best match
//!   the designed distances between the cues wins. So the design's distances must tell the
//!   cues apart ([`check_cue_design`]; for three cues, a scalene triangle). A further camera's
//!   cues are the detections whose rays meet the pair's.
//! - The pose is the least-squares rigid fit of the designed cues to the triangulated ones
//!   (every cue weighs alike), rather than the paper's frame built from two cue-to-cue
//!   directions ([`crate::fixture_frame`]), which trusts one cue more than the others.
//! - The detector measures the centre of each cue's image ellipse, which perspective moves off
//!   the projection of the disc's centre; the estimate predicts that offset from the current
//!   pose and models ([`crate::camera::disc_image_centre`]) and removes it (two rounds).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::cell::CellSetup;
use crate::camera::{disc_image_centre, triangulate, Cahvor};
use crate::error::{Error, Result};

/// The fewest cues a fixture design may have: three fix a rigid pose.
pub const MIN_CUES: usize = 3;
/// The most cues a fixture design may have (matching tries every labelling of the pairs of
/// detections that meet; six keep that search to milliseconds).
pub const MAX_CUES: usize = 6;

/// Detections beyond this many more than the design's cues per camera (most confident first)
/// are not tried in matching (six for three cues, as before more cues were allowed).
const EXTRA_CANDIDATES: usize = 3;
/// A candidate labelling whose distances between cues differ from the design's by more than
/// this (m) is not the cues.
const MAX_SHAPE_ERROR_M: f64 = 0.008;

/// One camera's images of the cues (px), in the design's order (one per designed cue).
pub type CueImages = Vec<Vector2<f64>>;

/// The fixture as the cameras see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureEstimate {
    /// The paper's `H_p`: PF → BF.
    pub bf_from_pf: Isometry3<f64>,
    /// The cue centres triangulated (BF, m), in the design's order.
    pub cues_bf_m: Vec<Vector3<f64>>,
    /// The cues as each camera measured them (px), design order: the paper's `P_C^U`, and the
    /// fixture's camera-space signature that repeat compares against. None for a camera that
    /// did not see every cue (left out of the estimate).
    pub cues_uv_px: Vec<Option<CueImages>>,
    /// Largest distance between a triangulated cue and its designed place under the fitted pose
    /// (m): how well the cues match the design.
    pub shape_residual_m: f64,
    /// Largest reprojection residual of a triangulated cue (px), after the ellipse correction.
    pub reprojection_residual_px: f64,
}

/// The rigid transform `T` minimising `Σ |T·from_i − to_i|²` (Kabsch/Horn, via the SVD of the
/// cross-covariance; the determinant guard excludes reflections), over three or more pairs
/// of points (m). Written here because nalgebra has the SVD but no rigid registration, and a
/// handful of points need nothing more.
pub fn rigid_fit(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Result<Isometry3<f64>> {
    check_point_sets(from, to)?;
    let cf = centroid(from);
    let ct = centroid(to);
    let mut h = Matrix3::zeros();
    for (f, t) in from.iter().zip(to) {
        h += (f - cf) * (t - ct).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => {
            return Err(Error::DegeneratePoints {
                what: "fixture pose",
                detail: "the SVD of the cue cross-covariance failed".into(),
            })
        }
    };
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(Translation3::from(ct - q * cf), q))
}

/// The transform `T = shift · Rz(ψ) · level` minimising `Σ |T·from_i − to_i|²` over the shift
/// and the turn ψ about BF's z, `level` fixed (a fixture resting on a level table): the 2-D
/// Kabsch solution in the horizontal plane, the height from the mean (three or more pairs of
/// points, m).
pub fn level_fit(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
    level: &UnitQuaternion<f64>,
) -> Result<Isometry3<f64>> {
    check_point_sets(from, to)?;
    let f: Vec<Vector3<f64>> = from.iter().map(|p| level * p).collect();
    let cf = centroid(&f);
    let ct = centroid(to);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (a, b) in f.iter().zip(to) {
        let (a, b) = (a - cf, b - ct);
        sxx += a.x * b.x + a.y * b.y;
        sxy += a.x * b.y - a.y * b.x;
    }
    if sxx.abs() + sxy.abs() < 1e-12 {
        return Err(Error::DegeneratePoints {
            what: "fixture pose",
            detail: "the cues do not span the plane".into(),
        });
    }
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), sxy.atan2(sxx));
    let q = turn * level;
    Ok(Isometry3::from_parts(Translation3::from(ct - turn * cf), q))
}

fn centroid(p: &[Vector3<f64>]) -> Vector3<f64> {
    p.iter().sum::<Vector3<f64>>() / p.len() as f64
}

fn check_point_sets(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Result<()> {
    if from.len() != to.len() || from.len() < MIN_CUES {
        return Err(Error::InvalidArgument {
            name: "points".into(),
            message: format!(
                "a fit needs two equal sets of at least {MIN_CUES} points; got {} and {}",
                from.len(),
                to.len()
            ),
        });
    }
    Ok(())
}

/// The largest difference (m) between the distances of the cues `p` and the design's `d`,
/// over every pair, with `p[k]` taken as design cue `perm[k]`.
fn distance_mismatch(p: &[Vector3<f64>], d: &[Vector3<f64>], perm: &[usize]) -> f64 {
    let mut worst: f64 = 0.0;
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            let measured = (p[a] - p[b]).norm();
            let design = (d[perm[a]] - d[perm[b]]).norm();
            worst = worst.max((measured - design).abs());
        }
    }
    worst
}

/// Calls `f` with every permutation of `0..n` but the identity (Heap's algorithm).
fn for_each_relabelling(n: usize, mut f: impl FnMut(&[usize])) {
    let mut perm: Vec<usize> = (0..n).collect();
    let mut c = vec![0usize; n];
    let mut i = 0;
    while i < n {
        if c[i] < i {
            if i % 2 == 0 {
                perm.swap(0, i);
            } else {
                perm.swap(c[i], i);
            }
            f(&perm);
            c[i] += 1;
            i = 0;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
}

/// Checks that a fixture design's cues (PF, m) can be found and labelled: between
/// [`MIN_CUES`] and [`MAX_CUES`] of them, finite, on the cue plane y = 0 of PF, not all on one
/// line, and told apart by their distances — every relabelling of the cues (other than none)
/// changes some distance between two of them by at least `min_side_difference_m`, so that
/// measurement noise cannot swap two cues. For three cues this is a scalene triangle whose
/// sides differ pairwise by that much.
pub fn check_cue_design(cues_pf_m: &[Vector3<f64>], min_side_difference_m: f64) -> Result<()> {
    let n = cues_pf_m.len();
    let degenerate = |detail: String| Error::DegeneratePoints {
        what: "fixture design",
        detail,
    };
    if !(MIN_CUES..=MAX_CUES).contains(&n) {
        return Err(degenerate(format!(
            "{n} cues: a fixture needs {MIN_CUES} to {MAX_CUES}"
        )));
    }
    for (k, p) in cues_pf_m.iter().enumerate() {
        if let Some(x) = p.iter().copied().find(|x| !x.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("cue {k} position"),
                value: x,
            });
        }
        if p.y.abs() > 1e-9 {
            return Err(degenerate(format!(
                "cue {k} is at y = {:.4} m: every cue is on the cue plane y = 0 of PF",
                p.y
            )));
        }
    }
    let spread = cues_pf_m
        .iter()
        .map(|p| (p - cues_pf_m[0]).norm())
        .fold(0.0, f64::max);
    let collinear = (1..n).all(|a| {
        (a + 1..n).all(|b| {
            (cues_pf_m[a] - cues_pf_m[0])
                .cross(&(cues_pf_m[b] - cues_pf_m[0]))
                .norm()
                < 1e-6 * spread * spread
        })
    });
    if collinear {
        return Err(degenerate("the cues are on one line".into()));
    }
    let mut closest = (f64::INFINITY, Vec::new());
    for_each_relabelling(n, |perm| {
        let e = distance_mismatch(cues_pf_m, cues_pf_m, perm);
        if e < closest.0 {
            closest = (e, perm.to_vec());
        }
    });
    if closest.0 < min_side_difference_m {
        let moved: Vec<String> = (0..n)
            .filter(|&k| closest.1[k] != k)
            .map(|k| format!("{k}→{}", closest.1[k]))
            .collect();
        return Err(degenerate(format!(
            "relabelling the cues {} keeps every distance between them within {:.4} m: they must differ by at least {min_side_difference_m} m to tell the cues apart",
            moved.join(", "),
            closest.0
        )));
    }
    Ok(())
}

/// The cues as detection matched them: each camera's cues in design order, or None for a
/// camera that does not see every cue (left out of the fixture estimate, with the reason).
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedCues {
    /// Camera i's cues (px, design order), None where camera i is left out.
    pub per_camera: Vec<Option<CueImages>>,
    /// Why each left-out camera is: `camera i (name) …`.
    pub left_out: Vec<String>,
}

/// The best labelling of the cues seen by cameras `a` and `b`: of every way to take one
/// detection of each camera for each designed cue, the one whose triangulated points have the
/// smallest reprojection residual and best match the designed distances between the cues
/// (score: the worst residual over `max_residual_px` plus the worst distance mismatch over
/// [`MAX_SHAPE_ERROR_M`], both within their bound). Returns their cues in design order, or
/// None when no labelling forms the design.
///
/// The search triangulates each pair of detections once, keeps those whose rays meet, and
/// labels them cue by cue, cutting a branch as soon as a distance to an earlier cue is off by
/// more than the bound or its score cannot beat the best.
fn match_pair(
    models: &[Cahvor],
    setup: &CellSetup,
    detections: &[Vec<Vector2<f64>>],
    (ia, ib): (usize, usize),
    max_residual_px: f64,
) -> Result<Option<(CueImages, CueImages)>> {
    let design = &setup.cues_pf_m;
    let n = design.len();
    let take = n + EXTRA_CANDIDATES;
    let a: Vec<Vector2<f64>> = detections[ia].iter().take(take).copied().collect();
    let b: Vec<Vector2<f64>> = detections[ib].iter().take(take).copied().collect();
    let pair = [models[ia], models[ib]];
    // Every pair of detections whose rays meet: (index in a, index in b, point, worst px).
    let mut meets: Vec<(usize, usize, Vector3<f64>, f64)> = Vec::new();
    for (i, ua) in a.iter().enumerate() {
        for (j, ub) in b.iter().enumerate() {
            if let Ok(t) = triangulate(&pair, &[*ua, *ub]) {
                let worst = t.residuals_px.iter().map(|r| r.norm()).fold(0.0, f64::max);
                if worst <= max_residual_px {
                    meets.push((i, j, t.point, worst));
                }
            }
        }
    }
    struct Search<'a> {
        meets: &'a [(usize, usize, Vector3<f64>, f64)],
        design: &'a [Vector3<f64>],
        max_residual_px: f64,
        chosen: Vec<usize>,
        best: Option<(f64, Vec<usize>)>,
    }
    impl Search<'_> {
        fn go(&mut self, worst_px: f64, shape: f64) {
            let score = worst_px / self.max_residual_px + shape / MAX_SHAPE_ERROR_M;
            if self.best.as_ref().is_some_and(|b| score >= b.0) {
                return;
            }
            let k = self.chosen.len();
            if k == self.design.len() {
                self.best = Some((score, self.chosen.clone()));
                return;
            }
            for m in 0..self.meets.len() {
                let (i, j, p, px) = self.meets[m];
                if self
                    .chosen
                    .iter()
                    .any(|&c| self.meets[c].0 == i || self.meets[c].1 == j)
                {
                    continue;
                }
                let mut sh = shape;
                for (l, &c) in self.chosen.iter().enumerate() {
                    let measured = (p - self.meets[c].2).norm();
                    let designed = (self.design[k] - self.design[l]).norm();
                    sh = sh.max((measured - designed).abs());
                }
                if sh > MAX_SHAPE_ERROR_M {
                    continue;
                }
                self.chosen.push(m);
                self.go(worst_px.max(px), sh);
                self.chosen.pop();
            }
        }
    }
    let mut search = Search {
        meets: &meets,
        design,
        max_residual_px,
        chosen: Vec::with_capacity(n),
        best: None,
    };
    search.go(0.0, 0.0);
    Ok(search.best.map(|(_, chosen)| {
        (
            chosen.iter().map(|&m| a[meets[m].0]).collect(),
            chosen.iter().map(|&m| b[meets[m].1]).collect(),
        )
    }))
}

/// Finds and labels the cues: `detections[i]` are camera i's cue detections (px, most
/// confident first).
///
/// The correspondence comes from a pair of cameras: the first two, in camera order, that each
/// have a detection for every cue and whose detections form the design's cues, matched as
/// the paper's pair is. Every other camera's cue is its detection whose ray meets the pair's
/// rays through that cue best (within `max_residual_px` in all three views); a camera with no
/// such detection
/// for a cue is left out (named in [`MatchedCues::left_out`]), so a further camera adds to the
/// estimate where it sees every cue and never stops it. At least two cameras must see every
/// cue.
pub fn match_cues(
    models: &[Cahvor],
    setup: &CellSetup,
    detections: &[Vec<Vector2<f64>>],
    max_residual_px: f64,
    min_side_difference_m: f64,
) -> Result<MatchedCues> {
    check_cue_design(&setup.cues_pf_m, min_side_difference_m)?;
    if models.len() < 2 || detections.len() != models.len() {
        return Err(Error::InvalidArgument {
            name: "cameras".into(),
            message: format!(
                "detection needs at least two cameras with detections each; got {} models and {} detection lists",
                models.len(),
                detections.len()
            ),
        });
    }
    let n = setup.cues_pf_m.len();
    let name = |i: usize| format!("camera {} ({})", i, setup.cameras[i].name);
    let lost = |i: usize| {
        format!(
            "{} sees {} of the {n} cues: a cue is lost (occluded, off the image, or not lit)",
            name(i),
            detections[i].len()
        )
    };
    let seeing: Vec<usize> = (0..models.len())
        .filter(|&i| detections[i].len() >= n)
        .collect();
    if seeing.len() < 2 {
        let why: Vec<String> = (0..models.len())
            .filter(|i| !seeing.contains(i))
            .map(lost)
            .collect();
        return Err(Error::CuesNotFound(why.join("; ")));
    }
    let mut found = None;
    'pairs: for (k, &ia) in seeing.iter().enumerate() {
        for &ib in &seeing[k + 1..] {
            if let Some(m) = match_pair(models, setup, detections, (ia, ib), max_residual_px)? {
                found = Some((ia, ib, m));
                break 'pairs;
            }
        }
    }
    let Some((ia, ib, (ta, tb))) = found else {
        let names: Vec<String> = seeing
            .iter()
            .map(|&i| setup.cameras[i].name.clone())
            .collect();
        return Err(Error::CuesNotFound(format!(
            "no {n} detections in cameras {} form the fixture's cues (reprojection ≤ {max_residual_px} px, distances between cues within {} mm of the design)",
            if names.len() == 2 {
                format!("{} and {}", names[0], names[1])
            } else {
                format!("{} (any two)", names.join(", "))
            },
            MAX_SHAPE_ERROR_M * 1e3
        )));
    };
    let mut per_camera: Vec<Option<CueImages>> = vec![None; models.len()];
    per_camera[ia] = Some(ta.clone());
    per_camera[ib] = Some(tb.clone());
    let mut left_out = Vec::new();
    // Further cameras: each cue is the detection that, triangulated with the pair's, leaves
    // the smallest reprojection residual in all three views. (Not the detection nearest the
    // pair's triangulated cue: along the pair's line of sight a pixel of disparity is 14 mm,
    // and a camera that sees that depth across its image puts its cue millimetres from the
    // pair's estimate, which is what it is there to correct.)
    'cameras: for i in 0..models.len() {
        if i == ia || i == ib {
            continue;
        }
        if detections[i].len() < n {
            left_out.push(lost(i));
            continue;
        }
        let trio = [models[ia], models[ib], models[i]];
        let mut cues = vec![Vector2::zeros(); n];
        for c in 0..n {
            let best = detections[i]
                .iter()
                .take(n + EXTRA_CANDIDATES)
                .filter_map(|d| {
                    let t = triangulate(&trio, &[ta[c], tb[c], *d]).ok()?;
                    let worst = t.residuals_px.iter().map(|r| r.norm()).fold(0.0, f64::max);
                    Some((worst, *d))
                })
                .min_by(|x, y| x.0.total_cmp(&y.0));
            match best {
                Some((worst, d)) if worst <= max_residual_px => cues[c] = d,
                _ => {
                    left_out.push(format!(
                        "{}: no detection meets the other cameras' rays through cue {c} within {max_residual_px} px",
                        name(i)
                    ));
                    continue 'cameras;
                }
            }
        }
        per_camera[i] = Some(cues);
    }
    Ok(MatchedCues {
        per_camera,
        left_out,
    })
}

/// Algorithm 1's `estimate3DPose(P_C^U, Γ_C)`: the fixture pose from labelled cue images
/// (`cues_uv_px[i]` for camera i, design order; None for a camera left out) and the current
/// models. Every camera with cues takes part; at least two must.
///
/// With `level`, the fixture is taken to rest on a level table, as the cell file says (its
/// PF axis along the cue plane's normal is BF's z, as at its nominal pose): the cue plane's
/// height is the mean height of the triangulated cues, each cue is where the cameras' rays
/// through it meet that plane (the mean over cameras), and the pose is a turn about BF's z
/// plus a shift ([`level_fit`]). At a 150 mm baseline stereo depth is 14 mm per pixel of
/// disparity while a ray meets a known plane to a tenth of that, so this trades the depth
/// noise of three cues (which tilts the frame) for that of their mean height.
pub fn estimate_fixture(
    models: &[Cahvor],
    setup: &CellSetup,
    cues_uv_px: &[Option<CueImages>],
    level: bool,
) -> Result<FixtureEstimate> {
    if cues_uv_px.len() != models.len() {
        return Err(Error::InvalidArgument {
            name: "cues_uv_px".into(),
            message: format!(
                "{} cameras' cues for {} models: one entry per camera",
                cues_uv_px.len(),
                models.len()
            ),
        });
    }
    // The cameras that saw every cue, their models and their cues.
    let used: Vec<usize> = (0..models.len())
        .filter(|&i| cues_uv_px[i].is_some())
        .collect();
    if used.len() < 2 {
        return Err(Error::Triangulation(format!(
            "{} camera(s) saw every cue: the fixture needs two",
            used.len()
        )));
    }
    let used_models: Vec<Cahvor> = used.iter().map(|&i| models[i]).collect();
    let models = used_models.as_slice();
    let measured: Vec<CueImages> = used.iter().filter_map(|&i| cues_uv_px[i].clone()).collect();
    let n = setup.cues_pf_m.len();
    if let Some(bad) = measured.iter().find(|cam| cam.len() != n) {
        return Err(Error::InvalidArgument {
            name: "cues_uv_px".into(),
            message: format!(
                "a camera has {} cue images for the design's {n} cues",
                bad.len()
            ),
        });
    }
    let mut corrected: Vec<CueImages> = measured.clone();
    let mut result = None;
    for round in 0..3 {
        let mut pts = vec![Vector3::zeros(); n];
        let mut worst_px: f64 = 0.0;
        for c in 0..n {
            let uvs: Vec<Vector2<f64>> = corrected.iter().map(|cam| cam[c]).collect();
            let t = triangulate(models, &uvs)?;
            pts[c] = t.point;
            for r in &t.residuals_px {
                worst_px = worst_px.max(r.norm());
            }
        }
        let bf_from_pf = if level {
            let height = centroid(&pts).z;
            for (c, p) in pts.iter_mut().enumerate() {
                let mut sum = Vector3::zeros();
                for (m, cam) in models.iter().zip(&corrected) {
                    let ray = m.unproject(&cam[c]);
                    let t = (height - ray.origin.z) / ray.direction.z;
                    if !(t.is_finite() && t > 0.0) {
                        return Err(Error::Triangulation(format!(
                            "cue {c}: a camera's ray does not meet the cue plane (z = {height:.4} m)"
                        )));
                    }
                    sum += ray.origin + t * ray.direction;
                }
                *p = sum / models.len() as f64;
            }
            level_fit(&setup.cues_pf_m, &pts, &setup.nominal_bf_from_pf.rotation)?
        } else {
            rigid_fit(&setup.cues_pf_m, &pts)?
        };
        let shape = (0..n)
            .map(|c| {
                (bf_from_pf * nalgebra::Point3::from(setup.cues_pf_m[c])
                    - nalgebra::Point3::from(pts[c]))
                .norm()
            })
            .fold(0.0, f64::max);
        result = Some(FixtureEstimate {
            bf_from_pf,
            cues_bf_m: pts,
            cues_uv_px: cues_uv_px.to_vec(),
            shape_residual_m: shape,
            reprojection_residual_px: worst_px,
        });
        if round == 2 {
            break;
        }
        // The ellipse-centre offset predicted at the designed cue places under this pose.
        let normal = bf_from_pf.rotation * setup.cue_normal_pf;
        for (i, m) in models.iter().enumerate() {
            for c in 0..n {
                let centre = bf_from_pf * nalgebra::Point3::from(setup.cues_pf_m[c]);
                let offset = match (
                    disc_image_centre(m, &centre.coords, &normal, setup.cue_radius_m),
                    m.project(&centre.coords),
                ) {
                    (Some(e), Some(p)) => e - p,
                    _ => Vector2::zeros(),
                };
                corrected[i][c] = measured[i][c] - offset;
            }
        }
    }
    Ok(result.expect("three rounds"))
}
