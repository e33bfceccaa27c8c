//! Which of the blinking lights each camera sees is the tool's LED.
//!
//! A camera's detector reports every light that blinks with the LED: the LED, and its mirror
//! images on the part's sheet steel and the fixture's glossy plate (in phase with it, often
//! as bright). The engine knows where the LED should be — the robot reports the LED's pose
//! (BF), and the current camera models project it (CS_i) — and that the LED is above the
//! fixture's cue plane (the plate's top: the preplan keeps the tool above it, the targets are
//! on the part that stands on it). So, for one observation (the same instant in every
//! camera):
//!
//! 1. **Gate.** Each camera keeps the candidates within `gate_px` of the reported LED's
//!    projection. The gate shrinks as the models improve: wide ([`NOMINAL_GATE_PX`]) while the
//!    models are the nominal pinholes, then [`GATE_RMS_FACTOR`] × the last fit's RMS residual,
//!    never below [`MIN_GATE_PX`].
//! 2. **Combinations.** Every choice of one kept candidate (or none) per camera is scored by
//!    the sum of the squared distances (px²) of the chosen ones from their predictions, plus
//!    `gate_px²` for each camera that had candidates and chose none.
//! 3. **Geometry.** A choice seen by two or more cameras is triangulated with the current
//!    models; it is refused when its rays do not meet (a residual above `gate_px`: an LED in one
//!    camera with a mirror image in another) or when the point lies more than
//!    [`BELOW_SURFACE_MARGIN_M`] below the cue plane (the mirror image of the LED in the plate,
//!    or in the part's flat sheet on it: a reflection is as far below the mirror as the LED is
//!    above it).
//! 4. **Ambiguity.** The best valid choice wins unless another valid choice that picks a
//!    *different* candidate in some camera scores within [`AMBIGUITY_RATIO`] of it; then those
//!    cameras report nothing for this observation (the LED and a mirror image a few pixels
//!    apart, with models not yet good enough to tell them apart).
//!
//! Every candidate not chosen is counted as rejected ([`LedChoice::rejected`]); none is used
//! silently.

use nalgebra::{Vector2, Vector3};

use crate::camera::{triangulate, Cahvor};

/// The gate (px) while the models are the nominal pinholes, before any fit: the default
/// cell's nominal cameras are off by 1–2 cm and ~1°, which moves the LED's image by up to
/// about 30 px (measured over the preplan's sweep); mirror images on the plate sit 60–200 px
/// from the LED there.
pub const NOMINAL_GATE_PX: f64 = 60.0;

/// Once fitted, the gate is this many times the fit's RMS residual (px) ...
pub const GATE_RMS_FACTOR: f64 = 10.0;

/// ... and never below this (px): the fitted models predict the LED to ~0.5 px over the
/// volume, and the arm's repeatability adds a few tenths.
pub const MIN_GATE_PX: f64 = 4.0;

/// A triangulated choice this far (m) below the cue plane is a reflection: more than the
/// fitted models' triangulation error (sub-millimetre), and less than the nominal models'
/// error is not needed — the preplan keeps the LED ≥ 3 cm above the plane, so its mirror image
/// is ≥ 6 cm below it.
pub const BELOW_SURFACE_MARGIN_M: f64 = 0.01;

/// A second interpretation whose score is within this factor of the best one's makes the
/// choice ambiguous (squared px: a factor 4 is the second candidate at under twice the
/// distance from the prediction).
pub const AMBIGUITY_RATIO: f64 = 4.0;

/// At most this many candidates per camera are considered (the nearest to the prediction).
const MAX_CANDIDATES: usize = 4;

/// The plane the LED stays above (BF): a point on it and its unit normal toward the LED's side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// A point of the plane (BF, m).
    pub point_bf_m: Vector3<f64>,
    /// Unit normal (BF), pointing up toward the tool.
    pub normal_bf: Vector3<f64>,
}

/// The engine's choice for one observation.
#[derive(Debug, Clone, PartialEq)]
pub struct LedChoice {
    /// The LED's image position per camera (px, CS_i); None where no candidate was accepted.
    pub uv_px: Vec<Option<Vector2<f64>>>,
    /// Candidates reported but not chosen (outside the gate, refused by the geometry, or
    /// ambiguous), summed over the cameras.
    pub rejected: usize,
}

/// Picks the LED among each camera's `candidates` (px) for an LED the robot reports at
/// `reported_led_bf` (m), with the current `models` and gate `gate_px`; `surface` is the cue
/// plane, when known. See the module docs.
pub fn choose_led(
    models: &[Cahvor],
    candidates: &[Vec<Vector2<f64>>],
    reported_led_bf: &Vector3<f64>,
    gate_px: f64,
    surface: Option<&Surface>,
) -> LedChoice {
    let total: usize = candidates.iter().map(Vec::len).sum();
    // 1. The gate: each camera's candidates near the prediction, nearest first.
    let kept: Vec<Vec<(Vector2<f64>, f64)>> = models
        .iter()
        .zip(candidates)
        .map(|(m, cands)| {
            let Some(pred) = m.project(reported_led_bf) else {
                return Vec::new();
            };
            let mut k: Vec<(Vector2<f64>, f64)> = cands
                .iter()
                .map(|uv| (*uv, (uv - pred).norm()))
                .filter(|(_, d)| d.is_finite() && *d <= gate_px)
                .collect();
            k.sort_by(|a, b| a.1.total_cmp(&b.1));
            k.truncate(MAX_CANDIDATES);
            k
        })
        .collect();
    // 2–3. Every combination (None or one kept candidate per camera), judged.
    let n = models.len();
    let mut judged: Vec<(Vec<Option<usize>>, Verdict)> = Vec::new();
    let mut pick: Vec<Option<usize>> = vec![None; n];
    loop {
        judged.push((pick.clone(), judge(models, &kept, &pick, gate_px, surface)));
        // Next combination (odometer over cameras; each digit None, 0, 1, ...).
        let mut cam = 0;
        while cam < n {
            pick[cam] = match pick[cam] {
                None if !kept[cam].is_empty() => Some(0),
                Some(i) if i + 1 < kept[cam].len() => Some(i + 1),
                _ => None,
            };
            if pick[cam].is_some() {
                break;
            }
            cam += 1;
        }
        if cam == n {
            break;
        }
    }
    // A candidate that triangulates below the surface with another camera's, and with no
    // other camera's into a valid point, is a reflection: not to be used alone either.
    let seen_by_several = |c: &[Option<usize>]| c.iter().filter(|p| p.is_some()).count() >= 2;
    let reflected = |cam: usize, i: usize| {
        let with = |v: fn(&Verdict) -> bool| {
            judged
                .iter()
                .any(|(c, verdict)| c[cam] == Some(i) && seen_by_several(c) && v(verdict))
        };
        with(|v| *v == Verdict::Below) && !with(|v| matches!(v, Verdict::Valid(_)))
    };
    let valid: Vec<(f64, &Vec<Option<usize>>)> = judged
        .iter()
        .filter_map(|(c, v)| match v {
            Verdict::Valid(s) => Some((*s, c)),
            _ => None,
        })
        .filter(|(_, c)| {
            seen_by_several(c)
                || c.iter()
                    .enumerate()
                    .all(|(cam, p)| p.is_none_or(|i| !reflected(cam, i)))
        })
        .collect();
    let best = valid.iter().min_by(|a, b| a.0.total_cmp(&b.0));
    let mut uv_px: Vec<Option<Vector2<f64>>> = vec![None; n];
    if let Some((_, best)) = best {
        for cam in 0..n {
            let Some(i) = best[cam] else { continue };
            // 4. Ambiguity: a valid reading with another candidate in this camera, nearly
            //    as near the prediction.
            let d2 = kept[cam][i].1.powi(2);
            let unsure = valid.iter().any(|(_, c)| {
                c[cam].is_some_and(|j| j != i && kept[cam][j].1.powi(2) < AMBIGUITY_RATIO * d2)
            });
            if !unsure {
                uv_px[cam] = Some(kept[cam][i].0);
            }
        }
    }
    let chosen = uv_px.iter().filter(|u| u.is_some()).count();
    LedChoice {
        uv_px,
        rejected: total - chosen,
    }
}

/// What the geometry says of one combination.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    /// Possible, with this score (px²).
    Valid(f64),
    /// Its rays do not meet.
    Inconsistent,
    /// It triangulates below the surface: a reflection.
    Below,
}

/// Judges one combination: its score (px²), or why the geometry refuses it.
fn judge(
    models: &[Cahvor],
    kept: &[Vec<(Vector2<f64>, f64)>],
    pick: &[Option<usize>],
    gate_px: f64,
    surface: Option<&Surface>,
) -> Verdict {
    let mut s = 0.0;
    let (mut ms, mut uvs) = (Vec::new(), Vec::new());
    for (cam, p) in pick.iter().enumerate() {
        match p {
            Some(i) => {
                let (uv, d) = kept[cam][*i];
                s += d * d;
                ms.push(models[cam]);
                uvs.push(uv);
            }
            None if !kept[cam].is_empty() => s += gate_px * gate_px,
            None => {}
        }
    }
    if uvs.len() >= 2 {
        let Ok(t) = triangulate(&ms, &uvs) else {
            return Verdict::Inconsistent;
        };
        if t.residuals_px.iter().any(|r| r.norm() > gate_px) {
            return Verdict::Inconsistent;
        }
        if let Some(sf) = surface {
            if (t.point - sf.point_bf_m).dot(&sf.normal_bf) < -BELOW_SURFACE_MARGIN_M {
                return Verdict::Below;
            }
        }
    }
    Verdict::Valid(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Intrinsics, Pinhole};
    use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

    /// Two cameras 0.15 m apart, 1 m above a plane z = 0 and 0.6 m to its side, looking at
    /// the origin (camera frame: x right, y down, z forward).
    fn rig() -> Vec<Cahvor> {
        [-0.075, 0.075]
            .iter()
            .map(|x| {
                let eye = Vector3::new(*x, -0.6, 1.0);
                let z = (-eye).normalize();
                let xc = z.cross(&Vector3::z()).normalize();
                let yc = z.cross(&xc);
                let r = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
                    xc.transpose(),
                    yc.transpose(),
                    z.transpose(),
                ]));
                let pin = Pinhole {
                    k: Intrinsics {
                        fx: 800.0,
                        fy: 800.0,
                        cx: 320.0,
                        cy: 240.0,
                    },
                    camera_from_world: Isometry3::from_parts(
                        Translation3::from(-(r * eye)),
                        UnitQuaternion::from_rotation_matrix(&r),
                    ),
                };
                Cahvor::from(pin.to_cahv())
            })
            .collect()
    }

    fn plane() -> Surface {
        Surface {
            point_bf_m: Vector3::zeros(),
            normal_bf: Vector3::z(),
        }
    }

    #[test]
    fn the_mirror_image_in_the_plane_is_refused_by_the_geometry() {
        let m = rig();
        let led = Vector3::new(0.02, 0.01, 0.08);
        let mirror = Vector3::new(led.x, led.y, -led.z);
        let see = |p: &Vector3<f64>| -> Vec<Vector2<f64>> {
            m.iter().map(|c| c.project(p).unwrap()).collect()
        };
        let (l, r) = (see(&led), see(&mirror));
        // Each camera sees both, mirror first; a wide gate lets both through.
        let cands = vec![vec![r[0], l[0]], vec![r[1], l[1]]];
        // The robot reports the LED 1 mm off (the arm's error), the models are exact.
        let reported = led + Vector3::new(0.001, 0.0, 0.0);
        let c = choose_led(&m, &cands, &reported, 500.0, Some(&plane()));
        assert_eq!(c.uv_px, vec![Some(l[0]), Some(l[1])]);
        assert_eq!(c.rejected, 2);
        // Only the mirror image seen (the LED hidden by the tool): nothing is used.
        let only = vec![vec![r[0]], vec![r[1]]];
        let c = choose_led(&m, &only, &reported, 500.0, Some(&plane()));
        assert_eq!(c.uv_px, vec![None, None]);
        assert_eq!(c.rejected, 2);
    }

    #[test]
    fn the_gate_keeps_the_led_and_drops_what_is_far() {
        let m = rig();
        let led = Vector3::new(0.0, 0.0, 0.05);
        let l: Vec<Vector2<f64>> = m.iter().map(|c| c.project(&led).unwrap()).collect();
        let far = Vector2::new(30.0, 0.0);
        let cands = vec![vec![l[0] + far], vec![l[1], l[1] + far]];
        let c = choose_led(&m, &cands, &led, 8.0, None);
        assert_eq!(c.uv_px, vec![None, Some(l[1])]);
        assert_eq!(c.rejected, 2);
    }

    #[test]
    fn two_candidates_a_few_pixels_apart_are_told_apart_only_by_a_tight_gate() {
        let m = rig();
        let led = Vector3::new(0.0, 0.0, 0.05);
        let l: Vec<Vector2<f64>> = m.iter().map(|c| c.project(&led).unwrap()).collect();
        // A candidate 3 px from the LED in camera 0, the LED 0.2 px from the prediction.
        let off = Vector2::new(0.2, 0.0);
        let cands = vec![vec![l[0] + off, l[0] + Vector2::new(0.0, 3.0)], vec![l[1]]];
        let c = choose_led(&m, &cands, &led, 4.0, None);
        assert_eq!(c.uv_px[0], Some(l[0] + off));
        assert_eq!(c.rejected, 1);
        // The prediction halfway between two candidates: ambiguous in camera 0 only.
        let halfway = vec![
            vec![
                l[0] + Vector2::new(0.0, -1.5),
                l[0] + Vector2::new(0.0, 1.5),
            ],
            vec![l[1]],
        ];
        let c = choose_led(&m, &halfway, &led, 4.0, None);
        assert_eq!(c.uv_px[0], None);
        assert_eq!(c.uv_px[1], Some(l[1]));
        assert_eq!(c.rejected, 2);
    }
}
