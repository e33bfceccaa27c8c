//! The taught poses as a table: one row per target, the tool pose in BF (mm, quaternion with
//! the scalar first) and in the fixture frame, the joints (deg), ABB configuration data and
//! the motion that reaches it.

use nalgebra::{Isometry3, UnitQuaternion};
use serde::Serialize;

use crate::engine::{Motion, TaughtProgram};
use crate::robot::{configuration, OpwArm};

/// One taught pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseRow {
    /// The target's id.
    pub id: String,
    /// How the repeat reaches it.
    pub motion: Motion,
    /// TCP position in BF (mm).
    pub bf_mm: [f64; 3],
    /// TCP orientation in BF: [q1 (scalar), q2, q3, q4].
    pub bf_quat: [f64; 4],
    /// TCP position in the fixture frame as detected (PF, mm).
    pub pf_mm: [f64; 3],
    /// TCP orientation in PF: [q1 (scalar), q2, q3, q4].
    pub pf_quat: [f64; 4],
    /// The taught joint solution (deg).
    pub joints_deg: [f64; 6],
    /// ABB configuration data [cf1, cf4, cf6, cfx].
    pub conf: [i32; 4],
}

fn q4(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let mut c = q.into_inner().coords;
    if c.w < 0.0 {
        c = -c;
    }
    [c.w, c.x, c.y, c.z]
}

fn mm(p: &Isometry3<f64>) -> [f64; 3] {
    (p.translation.vector * 1e3).into()
}

/// The rows of `program` (configuration data from `arm`, the controller's model).
pub fn pose_rows(program: &TaughtProgram, arm: &OpwArm) -> Vec<PoseRow> {
    let pf_from_bf = program.fixture.bf_from_pf.inverse();
    program
        .targets
        .iter()
        .map(|t| {
            let c = configuration(&arm.chain, &t.joints_rad);
            let pf = pf_from_bf * t.bf_from_tool;
            PoseRow {
                id: t.id.clone(),
                motion: t.motion,
                bf_mm: mm(&t.bf_from_tool),
                bf_quat: q4(&t.bf_from_tool.rotation),
                pf_mm: mm(&pf),
                pf_quat: q4(&pf.rotation),
                joints_deg: t.joints_rad.map(f64::to_degrees),
                conf: [c.cf1, c.cf4, c.cf6, c.cfx],
            }
        })
        .collect()
}

/// The rows as pretty JSON.
pub fn poses_json(rows: &[PoseRow]) -> String {
    serde_json::to_string_pretty(rows).expect("rows serialise")
}

/// The rows as CSV with a header (mm, quaternions, degrees).
pub fn poses_csv(rows: &[PoseRow]) -> String {
    let mut s = String::from(
        "id,motion,x_bf_mm,y_bf_mm,z_bf_mm,q1_bf,q2_bf,q3_bf,q4_bf,x_pf_mm,y_pf_mm,z_pf_mm,q1_pf,q2_pf,q3_pf,q4_pf,j1_deg,j2_deg,j3_deg,j4_deg,j5_deg,j6_deg,cf1,cf4,cf6,cfx\n",
    );
    for r in rows {
        let motion = match r.motion {
            Motion::Line => "line",
            Motion::ArcVia => "arc_via",
            Motion::ArcEnd => "arc_end",
        };
        let nums: Vec<String> = r
            .bf_mm
            .iter()
            .map(|x| format!("{x:.4}"))
            .chain(r.bf_quat.iter().map(|x| format!("{x:.9}")))
            .chain(r.pf_mm.iter().map(|x| format!("{x:.4}")))
            .chain(r.pf_quat.iter().map(|x| format!("{x:.9}")))
            .chain(r.joints_deg.iter().map(|x| format!("{x:.6}")))
            .chain(r.conf.iter().map(|x| x.to_string()))
            .collect();
        s += &format!("{},{},{}\n", r.id, motion, nums.join(","));
    }
    s
}
