//! Splitting a sampled path into straight lines and circular arcs, so that the robot can run
//! it as MoveL and MoveC instead of many short lines (the paper's future work).
//!
//! Greedy, from the first point: the longest run of points that stays within the tolerance
//! of the chord between its ends is a line candidate, the longest run within the tolerance
//! of the circle through its first, middle and last points (and in that circle's plane) an
//! arc candidate; the longer one is taken (a line when they tie), and the next piece starts
//! where it ended. Neighbouring pieces share their joint point.

use nalgebra::{Unit, Vector3};

/// A piece of the path over points `start..=end` (indices into the samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BeadPiece {
    /// A straight line.
    Line {
        /// First point.
        start: usize,
        /// Last point.
        end: usize,
    },
    /// A circular arc.
    Arc {
        /// First point.
        start: usize,
        /// Last point.
        end: usize,
        /// The circle's centre (same frame as the points).
        centre: Vector3<f64>,
        /// Its radius (m).
        radius: f64,
        /// The normal of its plane, turning from start to end by the right hand.
        axis: Unit<Vector3<f64>>,
    },
}

impl BeadPiece {
    /// First and last point.
    pub fn range(&self) -> (usize, usize) {
        match *self {
            BeadPiece::Line { start, end } | BeadPiece::Arc { start, end, .. } => (start, end),
        }
    }
}

/// A circle: centre, radius and the normal of its plane.
type Circle = (Vector3<f64>, f64, Unit<Vector3<f64>>);

/// The circle through three points: centre, radius and plane normal (by the right hand from
/// a through b to c), or None when they are (nearly) collinear.
pub fn fit_circle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Circle> {
    // The circumcentre: a + (|ac|² (ab × ac) × ab + |ab|² ac × (ab × ac)) / (2 |ab × ac|²).
    let ab = b - a;
    let ac = c - a;
    let n = ab.cross(&ac);
    let n2 = n.norm_squared();
    if n2 <= 1e-24 * ab.norm_squared() * ac.norm_squared() || n2 == 0.0 {
        return None;
    }
    let centre =
        a + (n.cross(&ab) * ac.norm_squared() + ac.cross(&n) * ab.norm_squared()) / (2.0 * n2);
    let radius = (a - centre).norm();
    Some((centre, radius, Unit::new_normalize(n)))
}

fn line_fits(p: &[Vector3<f64>], tol: f64) -> bool {
    let (a, b) = (p[0], p[p.len() - 1]);
    let d = b - a;
    let len = d.norm();
    if len <= 0.0 {
        return false;
    }
    let u = d / len;
    p.iter().all(|x| {
        let r = x - a;
        let s = r.dot(&u);
        (-tol..=len + tol).contains(&s) && (r - u * s).norm() <= tol
    })
}

fn arc_fit(p: &[Vector3<f64>], tol: f64) -> Option<Circle> {
    let (a, m, c) = (p[0], p[p.len() / 2], p[p.len() - 1]);
    let (centre, radius, axis) = fit_circle(&a, &m, &c)?;
    // Angles along the arc must grow monotonically and stay under a full turn.
    let e1 = (a - centre).normalize();
    let e2 = axis.cross(&e1);
    let mut last = -1e-9;
    for x in p {
        let r = x - centre;
        if (r.dot(&axis)).abs() > tol || (r.norm() - radius).abs() > tol {
            return None;
        }
        let mut ang = r.dot(&e2).atan2(r.dot(&e1));
        if ang < -1e-9 {
            ang += 2.0 * std::f64::consts::PI;
        }
        if ang < last {
            return None;
        }
        last = ang;
    }
    Some((centre, radius, axis))
}

/// Splits `points` (at least two) into lines and arcs within `tolerance` (m).
pub fn split_lines_and_arcs(points: &[Vector3<f64>], tolerance: f64) -> Vec<BeadPiece> {
    let n = points.len();
    let mut pieces = Vec::new();
    let mut i = 0;
    while i + 1 < n {
        let mut line_end = i + 1;
        while line_end + 1 < n && line_fits(&points[i..=line_end + 1], tolerance) {
            line_end += 1;
        }
        let mut arc: Option<(usize, Circle)> = None;
        let mut k = i + 2;
        while k < n {
            match arc_fit(&points[i..=k], tolerance) {
                Some(f) => arc = Some((k, f)),
                None if arc.is_some() => break,
                None => {}
            }
            k += 1;
        }
        match arc {
            Some((end, (centre, radius, axis))) if end > line_end => {
                pieces.push(BeadPiece::Arc {
                    start: i,
                    end,
                    centre,
                    radius,
                    axis,
                });
                i = end;
            }
            _ => {
                pieces.push(BeadPiece::Line {
                    start: i,
                    end: line_end,
                });
                i = line_end;
            }
        }
    }
    pieces
}
