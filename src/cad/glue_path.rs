//! The glue-path file (TOML): the bead drawn on the part as a sequence of lines, arcs and
//! curves through surface points, in PF, with the process around it — bead spacing, the
//! tool's standoff above the surface, its tilt across the bead, and the tolerance for
//! fitting arcs. The travel direction is the order of the segments and of their points.
//!
//! ```toml
//! unit = "m"                 # the mesh's unit (the mesh file carries none)
//! part = "bracket.obj"       # the mesh, relative to this file
//! bead_spacing_m = 0.010     # target spacing along the bead (m)
//! standoff_m = 0.003         # tool tip above the surface, along its normal (m)
//! tilt_deg = 30.0            # tool axis turned about the travel direction (deg)
//! reverse = false            # travel from the last segment's end to the first's start
//! arc_tolerance_m = 0.00005  # how far (m) a point may sit off a fitted line or arc
//! [[segments]]
//! kind = "line"              # from_pf_m, to_pf_m
//! [[segments]]
//! kind = "arc"               # centre_pf_m, from_pf_m, to_pf_m (the shorter way round)
//! [[segments]]
//! kind = "curve"             # points_pf_m: surface points the bead passes through
//! ```
//! Coordinates and lengths in this file are metres (the keys say so); `unit` is the mesh's.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::Deserialize;

use super::units::LengthUnit;
use crate::error::{parse_toml, read_text, Error, Result};

/// One piece of the bead as the file gives it (PF, m).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum PathSegmentSpec {
    /// A straight line.
    Line {
        /// Start (PF, m).
        from_pf_m: [f64; 3],
        /// End (PF, m).
        to_pf_m: [f64; 3],
    },
    /// A circular arc about `centre_pf_m`, from `from_pf_m` to `to_pf_m` the shorter way.
    Arc {
        /// Centre (PF, m).
        centre_pf_m: [f64; 3],
        /// Start (PF, m).
        from_pf_m: [f64; 3],
        /// End (PF, m); as far from the centre as the start.
        to_pf_m: [f64; 3],
    },
    /// A curve through surface points (a polyline, resampled at the bead spacing).
    Curve {
        /// The points in travel order (PF, m).
        points_pf_m: Vec<[f64; 3]>,
    },
}

/// A glue-path file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GluePath {
    /// The unit of the part's mesh file.
    pub unit: LengthUnit,
    /// The part's mesh (relative to this file).
    pub part: PathBuf,
    /// Spacing of the targets along the bead (m).
    pub bead_spacing_m: f64,
    /// Height of the tool tip above the surface along its normal (m).
    pub standoff_m: f64,
    /// The tool axis turned about the travel direction (deg), positive towards
    /// travel × normal: 0 is square to the surface.
    #[serde(default)]
    pub tilt_deg: f64,
    /// How far a bead point may be from the line or arc fitted through it (m).
    #[serde(default = "default_arc_tolerance")]
    pub arc_tolerance_m: f64,
    /// How far a path point may be from the surface before it counts as off the part (m).
    #[serde(default = "default_on_surface")]
    pub on_surface_tolerance_m: f64,
    /// Travel the bead from its last point to its first (default false: in the order given).
    #[serde(default)]
    pub reverse: bool,
    /// The bead's pieces, in travel order.
    pub segments: Vec<PathSegmentSpec>,
    /// Where the file was read from.
    #[serde(skip)]
    pub path: PathBuf,
}

fn default_arc_tolerance() -> f64 {
    5e-5
}

fn default_on_surface() -> f64 {
    1e-3
}

/// How far apart (m) the end of one segment and the start of the next may be: they must meet,
/// since the bead runs straight on from one to the next (a gap would be glued over).
pub const JOINT_TOLERANCE_M: f64 = 1e-4;

impl PathSegmentSpec {
    /// Where the segment starts and ends (PF, m), in travel order as given.
    pub fn ends(&self) -> ([f64; 3], [f64; 3]) {
        match self {
            PathSegmentSpec::Line { from_pf_m, to_pf_m }
            | PathSegmentSpec::Arc {
                from_pf_m, to_pf_m, ..
            } => (*from_pf_m, *to_pf_m),
            PathSegmentSpec::Curve { points_pf_m } => (
                points_pf_m.first().copied().unwrap_or_default(),
                points_pf_m.last().copied().unwrap_or_default(),
            ),
        }
    }
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl GluePath {
    /// Reads and checks a glue-path file; errors name the file and the key or segment.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let mut g: GluePath = parse_toml(&text, path)?;
        g.path = path.to_path_buf();
        g.validate()?;
        Ok(g)
    }

    /// The mesh file, resolved against this file's folder.
    pub fn part_path(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.part)
    }

    fn bad(&self, key: &str, message: String) -> Error {
        Error::InvalidArgument {
            name: format!("{}: {key}", self.path.display()),
            message,
        }
    }

    /// Checks every value; the error names the key or segment.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            ("bead_spacing_m", self.bead_spacing_m, 1e-4, 1.0),
            ("standoff_m", self.standoff_m, 0.0, 0.1),
            ("tilt_deg", self.tilt_deg, -60.0, 60.0),
            ("arc_tolerance_m", self.arc_tolerance_m, 1e-7, 0.01),
            (
                "on_surface_tolerance_m",
                self.on_surface_tolerance_m,
                1e-6,
                0.05,
            ),
        ];
        for (key, v, lo, hi) in checks {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(self.bad(key, format!("{v} is outside {lo}..{hi}")));
            }
        }
        if self.segments.is_empty() {
            return Err(self.bad("segments", "the path has no segments".into()));
        }
        for (i, s) in self.segments.iter().enumerate() {
            let key = format!("segments[{}]", i + 1);
            let finite = |p: &[f64; 3]| p.iter().all(|x| x.is_finite());
            match s {
                PathSegmentSpec::Line { from_pf_m, to_pf_m } => {
                    if !(finite(from_pf_m) && finite(to_pf_m)) {
                        return Err(self.bad(&key, "a point is not finite".into()));
                    }
                    if (v3(to_pf_m) - v3(from_pf_m)).norm() < 1e-6 {
                        return Err(self.bad(&key, "the line has no length".into()));
                    }
                }
                PathSegmentSpec::Arc {
                    centre_pf_m,
                    from_pf_m,
                    to_pf_m,
                } => {
                    if !(finite(centre_pf_m) && finite(from_pf_m) && finite(to_pf_m)) {
                        return Err(self.bad(&key, "a point is not finite".into()));
                    }
                    let (c, a, b) = (v3(centre_pf_m), v3(from_pf_m), v3(to_pf_m));
                    let (ra, rb) = ((a - c).norm(), (b - c).norm());
                    if ra < 1e-4 || (ra - rb).abs() > 1e-4 * ra.max(1.0) + 1e-6 {
                        return Err(self.bad(
                            &key,
                            format!(
                                "start and end are {:.6} m and {:.6} m from the centre (need equal, > 0.1 mm)",
                                ra, rb
                            ),
                        ));
                    }
                    let angle = (a - c).angle(&(b - c));
                    if !(angle > 1e-3 && angle < std::f64::consts::PI - 1e-3) {
                        return Err(self.bad(
                            &key,
                            format!(
                                "the arc turns {:.3}°: give a half turn or more as two arcs",
                                angle.to_degrees()
                            ),
                        ));
                    }
                }
                PathSegmentSpec::Curve { points_pf_m } => {
                    if points_pf_m.len() < 2 || !points_pf_m.iter().all(finite) {
                        return Err(
                            self.bad(&key, "a curve needs at least two finite points".into())
                        );
                    }
                }
            }
        }
        for (i, w) in self.segments.windows(2).enumerate() {
            let (end, start) = (v3(&w[0].ends().1), v3(&w[1].ends().0));
            let gap = (start - end).norm();
            if gap > JOINT_TOLERANCE_M {
                return Err(self.bad(
                    &format!("segments[{}]", i + 2),
                    format!(
                        "starts {:.2} mm from where segments[{}] ends (at most {} mm): \
                         consecutive segments must meet, or the gap is glued over; give two \
                         beads as two paths",
                        gap * 1e3,
                        i + 1,
                        JOINT_TOLERANCE_M * 1e3
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The bead sampled along its segments (PF, m): each segment cut into equal steps no
    /// longer than the bead spacing (an arc into an even number, so that it runs as whole
    /// MoveC pairs), consecutive segments sharing their joint. Each sample carries the
    /// 1-based segment it came from. With `reverse`, the same samples backwards.
    pub fn samples(&self) -> Vec<(Vector3<f64>, usize)> {
        let mut s = self.samples_forward();
        if self.reverse {
            s.reverse();
        }
        s
    }

    fn samples_forward(&self) -> Vec<(Vector3<f64>, usize)> {
        let mut out: Vec<(Vector3<f64>, usize)> = Vec::new();
        let push = |p: Vector3<f64>, seg: usize, out: &mut Vec<(Vector3<f64>, usize)>| {
            if out.last().is_none_or(|(q, _)| (q - p).norm() > 1e-6) {
                out.push((p, seg));
            }
        };
        let steps = |len: f64| ((len / self.bead_spacing_m).ceil() as usize).max(1);
        for (i, s) in self.segments.iter().enumerate() {
            let seg = i + 1;
            match s {
                PathSegmentSpec::Line { from_pf_m, to_pf_m } => {
                    let (a, b) = (v3(from_pf_m), v3(to_pf_m));
                    let n = steps((b - a).norm());
                    for k in 0..=n {
                        push(a + (b - a) * (k as f64 / n as f64), seg, &mut out);
                    }
                }
                PathSegmentSpec::Arc {
                    centre_pf_m,
                    from_pf_m,
                    to_pf_m,
                } => {
                    let (c, a, b) = (v3(centre_pf_m), v3(from_pf_m), v3(to_pf_m));
                    let (ra, rb) = (a - c, b - c);
                    let axis = ra.cross(&rb).normalize();
                    let angle = ra.angle(&rb);
                    let mut n = steps(angle * ra.norm());
                    n += n % 2;
                    for k in 0..=n {
                        let t = k as f64 / n as f64;
                        let rot = nalgebra::Rotation3::from_axis_angle(
                            &nalgebra::Unit::new_unchecked(axis),
                            angle * t,
                        );
                        // The radius blends from start to end (equal within the check).
                        let r = ra.norm() * (1.0 - t) + rb.norm() * t;
                        push(c + rot * ra.normalize() * r, seg, &mut out);
                    }
                }
                PathSegmentSpec::Curve { points_pf_m } => {
                    let pts: Vec<Vector3<f64>> = points_pf_m.iter().map(v3).collect();
                    let lens: Vec<f64> = pts.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
                    let total: f64 = lens.iter().sum();
                    let n = steps(total);
                    for k in 0..=n {
                        let mut s = total * k as f64 / n as f64;
                        let mut j = 0;
                        while j + 1 < lens.len() && s > lens[j] {
                            s -= lens[j];
                            j += 1;
                        }
                        let f = if lens[j] > 0.0 {
                            (s / lens[j]).min(1.0)
                        } else {
                            0.0
                        };
                        push(pts[j] + (pts[j + 1] - pts[j]) * f, seg, &mut out);
                    }
                }
            }
        }
        out
    }
}
