//! Analytic inverse kinematics for ortho-parallel arms with a spherical wrist (OPW), such as
//! the ABB IRB 140, through `rs-opw-kinematics`.
//!
//! The OPW parameters are read off the chain's geometry (Brandstötter et al., *An analytical
//! solution of the inverse kinematics problem of industrial serial manipulators with an
//! ortho-parallel basis and a spherical wrist*, 2014), for the ROS-Industrial URDF layout:
//! joint axes z, y, y, x, y, x with unrotated origins; `a1` = x of joint 2, `c1` = z of joints
//! 1 + 2, `c2` = z of joint 3, `c3` = x of joints 4 + 5, `a2` = −z of joints 4 + 5, `c4` = x of
//! joint 6, `b` = y offsets; joint-3 offset −90° (the URDF's zero has the forearm horizontal).
//! For the IRB 140 this gives the published a1 = 0.070, c1 = 0.352, c2 = 0.360, c3 = 0.380,
//! c4 = 0.065 m. The solver's flange frame and the URDF's `link_6` differ by a constant
//! transform, found at q = 0 and verified at other configurations: an arm whose geometry does
//! not fit the model is rejected when loaded, never solved wrongly.
//!
//! Every solution is expanded by ±2π on joints whose range allows it (joint 6 of the IRB 140
//! spans ±400°), filtered by the limits, checked by forward kinematics, and sorted nearest
//! first to a reference configuration.

use nalgebra::Isometry3;
use rs_opw_kinematics::kinematic_traits::Kinematics;
use rs_opw_kinematics::kinematics_impl::OPWKinematics;
use rs_opw_kinematics::parameters::opw_kinematics::Parameters;

use super::chain::{JointKind, SerialChain};
use crate::error::{Error, Result};

/// Joint positions of a 6-axis arm (rad).
pub type Joints = [f64; 6];

/// A 6-axis arm: its URDF chain (forward kinematics, limits, frames) and its analytic IK.
#[derive(Clone)]
pub struct OpwArm {
    /// The chain (nominal geometry, as the controller believes it).
    pub chain: SerialChain,
    /// The OPW parameters read off the chain (m, rad).
    pub parameters: Parameters,
    solver: OPWKinematics,
    /// `link6_from_flange`: the solver's flange frame in the URDF's last actuated link.
    link6_from_flange: Isometry3<f64>,
}

impl std::fmt::Debug for OpwArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpwArm")
            .field("robot", &self.chain.name)
            .field("parameters", &self.parameters)
            .finish()
    }
}

/// Position and orientation tolerance of the forward-kinematics check of every IK solution.
const IK_CHECK_M: f64 = 1e-7;
const IK_CHECK_RAD: f64 = 1e-7;

impl OpwArm {
    /// Builds the arm from a chain, reading the OPW parameters off its geometry.
    pub fn new(chain: SerialChain) -> Result<Self> {
        let bad = |m: String| Error::InvalidArgument {
            name: format!("robot `{}`", chain.name),
            message: format!("not an ortho-parallel arm with a spherical wrist: {m}"),
        };
        if chain.dof() != 6 {
            return Err(bad(format!(
                "needs 6 revolute joints in its chain, has {} actuated",
                chain.dof()
            )));
        }
        if let Some(j) = chain.joints.iter().find(|j| j.kind != JointKind::Revolute) {
            return Err(bad(format!(
                "needs 6 revolute joints; joint `{}` is prismatic",
                j.name
            )));
        }
        let expected = [
            nalgebra::Vector3::z(),
            nalgebra::Vector3::y(),
            nalgebra::Vector3::y(),
            nalgebra::Vector3::x(),
            nalgebra::Vector3::y(),
            nalgebra::Vector3::x(),
        ];
        for (j, e) in chain.joints.iter().zip(expected.iter()) {
            if (j.axis.into_inner() - e).norm() > 1e-9 || j.origin.rotation.angle() > 1e-9 {
                return Err(bad(format!(
                    "joint `{}` has axis {:?} or a rotated origin",
                    j.name,
                    j.axis.as_ref()
                )));
            }
        }
        let o: Vec<nalgebra::Vector3<f64>> = chain
            .joints
            .iter()
            .map(|j| j.origin.translation.vector)
            .collect();
        let parameters = Parameters {
            a1: o[1].x,
            a2: -(o[3].z + o[4].z),
            b: o[1].y + o[2].y + o[3].y + o[4].y + o[5].y,
            c1: o[0].z + o[1].z,
            c2: o[2].z,
            c3: o[3].x + o[4].x,
            c4: o[5].x,
            offsets: [0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
            sign_corrections: [1; 6],
            dof: 6,
        };
        let solver = OPWKinematics::new(parameters);
        let last = chain
            .links
            .iter()
            .find(|l| l.after_joints == 6)
            .map(|l| l.name.clone())
            .ok_or_else(|| bad("no link after joint 6".into()))?;
        let link6_at = |q: &Joints| chain.forward(q, &last);
        let zero = [0.0; 6];
        let link6_from_flange = link6_at(&zero)?.inverse() * solver.forward(&zero);
        let probes: [Joints; 4] = [
            [0.3, -0.4, 0.5, 1.0, -0.7, 2.0],
            [-1.2, 0.6, -1.5, -2.0, 1.1, -3.0],
            [2.0, 0.2, -0.3, 0.4, 0.5, 0.6],
            [-0.5, -1.0, 0.7, 2.5, -1.5, 5.0],
        ];
        for q in &probes {
            let urdf = link6_at(q)? * link6_from_flange;
            let opw = solver.forward(q);
            let d = urdf.inverse() * opw;
            if d.translation.vector.norm() > 1e-9 || d.rotation.angle() > 1e-9 {
                return Err(bad(format!(
                    "the analytic model disagrees with the URDF by {:.3e} m at q = {q:?}",
                    d.translation.vector.norm()
                )));
            }
        }
        Ok(OpwArm {
            chain,
            parameters,
            solver,
            link6_from_flange,
        })
    }

    /// Loads a URDF file and builds the arm.
    pub fn from_urdf_file(path: &std::path::Path) -> Result<Self> {
        Self::new(SerialChain::from_urdf_file(path)?)
    }

    /// Forward kinematics `bf_from_frame` (see [`SerialChain::forward`]).
    pub fn forward(&self, q: &Joints, frame: &str) -> Result<Isometry3<f64>> {
        self.chain.forward(q, frame)
    }

    /// Every joint solution inside the limits that puts `frame` at `bf_from_frame`, sorted by
    /// Euclidean joint distance to `near` (or to zero). An error says why there is none:
    /// out of reach, or reachable only outside the joint limits.
    pub fn inverse(
        &self,
        bf_from_frame: &Isometry3<f64>,
        frame: &str,
        near: Option<&Joints>,
    ) -> Result<Vec<Joints>> {
        let link = self.chain.frame(frame)?;
        if link.after_joints != 6 {
            return Err(Error::InvalidArgument {
                name: "frame".into(),
                message: format!(
                    "`{frame}` does not move with the last joint; it cannot be an IK target"
                ),
            });
        }
        let t = bf_from_frame;
        if !(t.translation.vector.iter().all(|x| x.is_finite())
            && t.rotation.coords.iter().all(|x| x.is_finite()))
        {
            return Err(Error::NotFinite {
                what: "IK target pose".into(),
                value: f64::NAN,
            });
        }
        let flange = t * link.fixed_from.inverse() * self.link6_from_flange;
        let raw = self.solver.inverse(&flange);
        if raw.is_empty() {
            let p = t.translation.vector;
            return Err(Error::Unreachable(format!(
                "`{frame}` at ({:.4}, {:.4}, {:.4}) m is out of the arm's reach",
                p.x, p.y, p.z
            )));
        }
        let mut out: Vec<Joints> = Vec::new();
        for s in &raw {
            if s.iter().any(|x| !x.is_finite()) {
                continue;
            }
            // Cross-check with the URDF's forward kinematics, once per solution: the 2π
            // variants below reach the same pose.
            let Ok(check) = self.chain.forward(s, frame) else {
                continue;
            };
            let d = check.inverse() * t;
            if d.translation.vector.norm() > IK_CHECK_M || d.rotation.angle() > IK_CHECK_RAD {
                continue;
            }
            for cand in self.expand_turns(s) {
                if self.chain.within_limits(&cand)
                    && !out
                        .iter()
                        .any(|o| o.iter().zip(&cand).all(|(a, b)| (a - b).abs() < 1e-9))
                {
                    out.push(cand);
                }
            }
        }
        if out.is_empty() {
            return Err(Error::Unreachable(format!(
                "`{frame}`: {} solution(s) exist but none inside the joint limits",
                raw.len()
            )));
        }
        let reference = near.copied().unwrap_or([0.0; 6]);
        let dist = |q: &Joints| {
            q.iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
        };
        out.sort_by(|a, b| dist(a).total_cmp(&dist(b)));
        Ok(out)
    }

    /// The solution nearest `near` (see [`OpwArm::inverse`]).
    pub fn inverse_nearest(
        &self,
        bf_from_frame: &Isometry3<f64>,
        frame: &str,
        near: &Joints,
    ) -> Result<Joints> {
        Ok(self.inverse(bf_from_frame, frame, Some(near))?[0])
    }

    /// All `q + 2πk` variants of a solution whose joints stay within [lower, upper] ± 2π.
    fn expand_turns(&self, s: &Joints) -> Vec<Joints> {
        let two_pi = 2.0 * std::f64::consts::PI;
        let mut out = vec![*s];
        for (i, j) in self.chain.joints.iter().enumerate() {
            if !(j.lower.is_finite() && j.upper.is_finite()) {
                continue; // a continuous joint: any turn will do, keep the solver's
            }
            let mut next = Vec::new();
            for q in &out {
                // Bring the solver's angle into the lowest turn at or above the lower limit.
                let mut base = q[i];
                while base - two_pi >= j.lower - 1e-9 {
                    base -= two_pi;
                }
                while base < j.lower - 1e-9 && base.is_finite() {
                    base += two_pi;
                }
                let mut x = base;
                let mut any = false;
                while x <= j.upper + 1e-9 {
                    let mut c = *q;
                    c[i] = x;
                    next.push(c);
                    any = true;
                    x += two_pi;
                }
                if !any {
                    next.push(*q); // outside the limits: the filter will say so
                }
            }
            out = next;
        }
        out
    }
}
