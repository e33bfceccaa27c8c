//! Detection (paper section III-C) and Algorithm 1's `estimate3DPose`: the three cues found
//! in every camera, put in correspondence and labelled, triangulated with the current models,
//! and the fixture pose `bf_from_pf` fitted to the cues' designed positions in PF.
//!
//! Three choices beyond the paper, each for precision or robustness:
//! - Correspondence and labels come from geometry: of all ways to pair the detections of two
//!   cameras (the first two that see every cue), the one whose triangulated triangle has the
//!   smallest reprojection residual and best matches the designed cue triangle wins; the
//!   labels (which cue is which) follow from the triangle's side lengths, so the cue triangle
//!   must be scalene. A further camera's cues are the detections whose rays meet the pair's.
//! - The pose is the least-squares rigid fit of the designed cues to the triangulated ones
//!   (all three cues weigh alike), rather than the paper's frame built from two cue-to-cue
//!   directions ([`crate::fixture_frame`]), which trusts one cue more than the others.
//! - The detector measures the centre of each cue's image ellipse, which perspective moves off
//!   the projection of the disc's centre; the estimate predicts that offset from the current
//!   pose and models ([`crate::camera::disc_image_centre`]) and removes it (two rounds).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::cell::CellSetup;
use crate::camera::{disc_image_centre, triangulate, Cahvor};
use crate::error::{Error, Result};

/// Detections beyond this many per camera (most confident first) are not tried in matching.
const MAX_CANDIDATES: usize = 6;
/// A candidate triangle whose sides differ from the design's by more than this (m) is not the
/// cue triangle.
const MAX_SHAPE_ERROR_M: f64 = 0.008;

/// One camera's images of the three cues (px), in the design's order.
pub type CueImages = [Vector2<f64>; 3];

/// The fixture as the cameras see it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureEstimate {
    /// The paper's `H_p`: PF → BF.
    pub bf_from_pf: Isometry3<f64>,
    /// The cue centres triangulated (BF, m), in the design's order.
    pub cues_bf_m: [Vector3<f64>; 3],
    /// The cues as each camera measured them (px), design order: the paper's `P_C^U`, and the
    /// fixture's camera-space signature that repeat compares against. None for a camera that
    /// did not see every cue (left out of the estimate).
    pub cues_uv_px: Vec<Option<CueImages>>,
    /// Largest distance between a triangulated cue and its designed place under the fitted pose
    /// (m): how well the cue triangle matches the design.
    pub shape_residual_m: f64,
    /// Largest reprojection residual of a triangulated cue (px), after the ellipse correction.
    pub reprojection_residual_px: f64,
}

/// The rigid transform `T` minimising `Σ |T·from_i − to_i|²` (Kabsch/Horn, via the SVD of the
/// cross-covariance; the determinant guard excludes reflections). Written here because
/// nalgebra has the SVD but no rigid registration, and three points need nothing more.
pub fn rigid_fit(from: &[Vector3<f64>; 3], to: &[Vector3<f64>; 3]) -> Result<Isometry3<f64>> {
    let cf = (from[0] + from[1] + from[2]) / 3.0;
    let ct = (to[0] + to[1] + to[2]) / 3.0;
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
/// Kabsch solution in the horizontal plane, the height from the mean.
pub fn level_fit(
    from: &[Vector3<f64>; 3],
    to: &[Vector3<f64>; 3],
    level: &UnitQuaternion<f64>,
) -> Result<Isometry3<f64>> {
    let f: Vec<Vector3<f64>> = from.iter().map(|p| level * p).collect();
    let cf = (f[0] + f[1] + f[2]) / 3.0;
    let ct = (to[0] + to[1] + to[2]) / 3.0;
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

fn sides(p: &[Vector3<f64>; 3]) -> [f64; 3] {
    [
        (p[1] - p[2]).norm(),
        (p[0] - p[2]).norm(),
        (p[0] - p[1]).norm(),
    ]
}

/// The labelling of three points that best matches the design: `perm[k]` is the index of the
/// measured point that is design cue `k`, with the largest side-length mismatch (m).
fn label_by_shape(measured: &[Vector3<f64>; 3], design: &[Vector3<f64>; 3]) -> ([usize; 3], f64) {
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let ds = sides(design);
    PERMS
        .iter()
        .map(|p| {
            let m = sides(&[measured[p[0]], measured[p[1]], measured[p[2]]]);
            let e = (0..3).map(|k| (m[k] - ds[k]).abs()).fold(0.0, f64::max);
            (*p, e)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("six permutations")
}

/// Checks that the design's cue triangle can be labelled by its sides.
fn check_design(setup: &CellSetup, min_side_difference_m: f64) -> Result<()> {
    let mut s = sides(&setup.cues_pf_m);
    s.sort_by(f64::total_cmp);
    if s[1] - s[0] < min_side_difference_m || s[2] - s[1] < min_side_difference_m {
        return Err(Error::DegeneratePoints {
            what: "fixture design",
            detail: format!(
                "the cue triangle's sides ({:.4}, {:.4}, {:.4} m) must differ by at least {min_side_difference_m} m to tell the cues apart",
                s[0], s[1], s[2]
            ),
        });
    }
    Ok(())
}

/// The cues as detection matched them: each camera's cues in design order, or None for a
/// camera that does not see all three (left out of the fixture estimate, with the reason).
#[derive(Debug, Clone, PartialEq)]
pub struct MatchedCues {
    /// Camera i's cues (px, design order), None where camera i is left out.
    pub per_camera: Vec<Option<CueImages>>,
    /// Why each left-out camera is: `camera i (name) …`.
    pub left_out: Vec<String>,
}

/// The best labelling of the cues seen by cameras `a` and `b`: of every way to pair three of
/// each one's detections, the one whose triangulated triangle has the smallest reprojection
/// residual and best matches the designed cue triangle. Returns their cues in design order, or
/// None when no pairing forms the triangle.
fn match_pair(
    models: &[Cahvor],
    setup: &CellSetup,
    detections: &[Vec<Vector2<f64>>],
    (ia, ib): (usize, usize),
    max_residual_px: f64,
) -> Result<Option<(CueImages, CueImages)>> {
    let a: Vec<Vector2<f64>> = detections[ia]
        .iter()
        .take(MAX_CANDIDATES)
        .copied()
        .collect();
    let b: Vec<Vector2<f64>> = detections[ib]
        .iter()
        .take(MAX_CANDIDATES)
        .copied()
        .collect();
    let pair = [models[ia], models[ib]];
    // (score, camera a's cues, camera b's cues), in candidate order.
    type Match = (f64, CueImages, CueImages);
    let mut best: Option<Match> = None;
    for i in 0..a.len() {
        for j in i + 1..a.len() {
            for k in j + 1..a.len() {
                let ta = [a[i], a[j], a[k]];
                for p in 0..b.len() {
                    for q in 0..b.len() {
                        for r in 0..b.len() {
                            if p == q || q == r || p == r {
                                continue;
                            }
                            let tb = [b[p], b[q], b[r]];
                            let mut pts = [Vector3::zeros(); 3];
                            let mut worst_px: f64 = 0.0;
                            let mut ok = true;
                            for c in 0..3 {
                                match triangulate(&pair, &[ta[c], tb[c]]) {
                                    Ok(t) => {
                                        pts[c] = t.point;
                                        for res in &t.residuals_px {
                                            worst_px = worst_px.max(res.norm());
                                        }
                                    }
                                    Err(_) => ok = false,
                                }
                            }
                            if !ok || worst_px > max_residual_px {
                                continue;
                            }
                            let (_, shape) = label_by_shape(&pts, &setup.cues_pf_m);
                            if shape > MAX_SHAPE_ERROR_M {
                                continue;
                            }
                            let score = worst_px / max_residual_px + shape / MAX_SHAPE_ERROR_M;
                            if best.as_ref().is_none_or(|bb| score < bb.0) {
                                best = Some((score, ta, tb));
                            }
                        }
                    }
                }
            }
        }
    }
    let Some((_, ta, tb)) = best else {
        return Ok(None);
    };
    let mut pts = [Vector3::zeros(); 3];
    for c in 0..3 {
        pts[c] = triangulate(&pair, &[ta[c], tb[c]])?.point;
    }
    let (perm, _) = label_by_shape(&pts, &setup.cues_pf_m);
    Ok(Some((
        [ta[perm[0]], ta[perm[1]], ta[perm[2]]],
        [tb[perm[0]], tb[perm[1]], tb[perm[2]]],
    )))
}

/// Finds and labels the cues: `detections[i]` are camera i's cue detections (px, most
/// confident first).
///
/// The correspondence comes from a pair of cameras: the first two, in camera order, that each
/// have three detections and whose detections form the cue triangle, matched as the paper's
/// pair is. Every other camera's cue is its detection whose ray meets the pair's rays through
/// that cue best (within `max_residual_px` in all three views); a camera with no such detection
/// for a cue is left out (named in [`MatchedCues::left_out`]), so a further camera adds to the
/// estimate where it sees every cue and never stops it. At least two cameras must see all three
/// cues.
pub fn match_cues(
    models: &[Cahvor],
    setup: &CellSetup,
    detections: &[Vec<Vector2<f64>>],
    max_residual_px: f64,
    min_side_difference_m: f64,
) -> Result<MatchedCues> {
    check_design(setup, min_side_difference_m)?;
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
    let name = |i: usize| format!("camera {} ({})", i, setup.cameras[i].name);
    let lost = |i: usize| {
        format!(
            "{} sees {} of the 3 cues: a cue is lost (occluded, off the image, or not lit)",
            name(i),
            detections[i].len()
        )
    };
    let seeing: Vec<usize> = (0..models.len())
        .filter(|&i| detections[i].len() >= 3)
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
            "no three detections in cameras {} form the fixture's cue triangle (reprojection ≤ {max_residual_px} px, sides within {} mm of the design)",
            if names.len() == 2 {
                format!("{} and {}", names[0], names[1])
            } else {
                format!("{} (any two)", names.join(", "))
            },
            MAX_SHAPE_ERROR_M * 1e3
        )));
    };
    let mut per_camera: Vec<Option<CueImages>> = vec![None; models.len()];
    per_camera[ia] = Some(ta);
    per_camera[ib] = Some(tb);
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
        if detections[i].len() < 3 {
            left_out.push(lost(i));
            continue;
        }
        let trio = [models[ia], models[ib], models[i]];
        let mut cues = [Vector2::zeros(); 3];
        for c in 0..3 {
            let best = detections[i]
                .iter()
                .take(MAX_CANDIDATES)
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
    let measured: Vec<CueImages> = used.iter().filter_map(|&i| cues_uv_px[i]).collect();
    let mut corrected: Vec<CueImages> = measured.clone();
    let mut result = None;
    for round in 0..3 {
        let mut pts = [Vector3::zeros(); 3];
        let mut worst_px: f64 = 0.0;
        for c in 0..3 {
            let uvs: Vec<Vector2<f64>> = corrected.iter().map(|cam| cam[c]).collect();
            let t = triangulate(models, &uvs)?;
            pts[c] = t.point;
            for r in &t.residuals_px {
                worst_px = worst_px.max(r.norm());
            }
        }
        let bf_from_pf = if level {
            let height = (pts[0].z + pts[1].z + pts[2].z) / 3.0;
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
        let shape = (0..3)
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
            for c in 0..3 {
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
