//! The twin's arm behind the serial protocol: the [`Executor`] of the virtual controller in a
//! rehearsal over the link, doing what the RAPID server does on a real controller (its own
//! work zone and speed caps, the tool by its offset, a path buffer of linear and circular
//! moves).

use nalgebra::Isometry3;

use super::twin_cell::{lock_twin, SharedTwin, INK_CONTACT_M};
use crate::engine::PathMove;
use crate::error::{Error, Result};
use crate::hardware::message::{
    joints_from_wire, joints_to_wire, ControllerError, Request, WirePose,
};
use crate::hardware::virtual_controller::BUFFER_CAPACITY;
use crate::hardware::{Executor, Safety};
use crate::robot::{controller_resolution, Joints};

/// Executes requests on the twin's arm.
pub struct TwinExecutor {
    twin: SharedTwin,
    safety: Option<Safety>,
    /// The arm's frames after the flange, as `tool0_from_frame`: a `TL` must name one of them.
    tools: Vec<(String, Isometry3<f64>)>,
    tool: Option<String>,
    tcp_speed_m_s: f64,
    joint_fraction: f64,
    buffer: Vec<PathMove>,
    via: Option<Isometry3<f64>>,
}

impl TwinExecutor {
    /// The executor of `twin`'s arm, with its own `safety` limits (None: the arm's only).
    pub fn new(twin: SharedTwin, safety: Option<Safety>) -> Result<Self> {
        let tools = {
            let t = lock_twin(&twin);
            let arm = t.arm();
            let q0 = [0.0; 6];
            let tool0 = arm.forward(&q0, "tool0")?;
            let mut tools = Vec::new();
            for l in arm.chain.links.iter().filter(|l| l.after_joints == 6) {
                tools.push((l.name.clone(), tool0.inverse() * arm.forward(&q0, &l.name)?));
            }
            tools
        };
        if let Some(s) = &safety {
            s.validate()?;
        }
        Ok(TwinExecutor {
            twin,
            safety,
            tools,
            tool: None,
            tcp_speed_m_s: 0.1,
            joint_fraction: 0.1,
            buffer: Vec::new(),
            via: None,
        })
    }

    fn tool(&self) -> std::result::Result<&str, ControllerError> {
        self.tool.as_deref().ok_or(ControllerError::UnknownTool)
    }

    fn pose(&self, p: &WirePose) -> std::result::Result<Isometry3<f64>, ControllerError> {
        let pose = p.to_isometry().ok_or(ControllerError::BadCommand)?;
        if let Some(s) = &self.safety {
            if !s.contains(&pose.translation.vector) {
                return Err(ControllerError::OutsideWorkZone);
            }
        }
        Ok(pose)
    }

    fn motion_error(e: Error) -> ControllerError {
        match e {
            Error::OutOfLimits { .. } | Error::Unreachable(_) => ControllerError::Unreachable,
            _ => ControllerError::MoveFailed,
        }
    }

    fn run(&mut self, r: &Request) -> std::result::Result<Vec<i64>, ControllerError> {
        match r {
            Request::Ping => Ok(Vec::new()),
            Request::Status => Ok(vec![0, self.buffer.len() as i64]),
            Request::Stop => {
                self.buffer.clear();
                self.via = None;
                Ok(Vec::new())
            }
            Request::SetTool(p) => {
                let want = p.to_isometry().ok_or(ControllerError::BadCommand)?;
                let found = self.tools.iter().find(|(_, t)| {
                    (t.translation.vector - want.translation.vector).norm() < 2e-6
                        && t.rotation.angle_to(&want.rotation) < 1e-5
                });
                self.tool = Some(found.ok_or(ControllerError::UnknownTool)?.0.clone());
                Ok(Vec::new())
            }
            Request::SetSpeed {
                tcp_dmm_s,
                joint_permille,
            } => {
                let v = controller_resolution::speed_from_counts(*tcp_dmm_s);
                let f = controller_resolution::fraction_from_counts(*joint_permille);
                if v <= 0.0 || !(f > 0.0 && f <= 1.0) {
                    return Err(ControllerError::BadCommand);
                }
                if let Some(s) = &self.safety {
                    if v * 1e3 > s.max_tcp_speed_mm_s || f > s.max_joint_speed_fraction {
                        return Err(ControllerError::SpeedCap);
                    }
                }
                self.tcp_speed_m_s = v;
                self.joint_fraction = f;
                Ok(Vec::new())
            }
            // The twin stops at every point (fine); the zone is accepted and not modelled.
            Request::SetZone { zone_um } if *zone_um >= 0 => Ok(Vec::new()),
            Request::SetZone { .. } => Err(ControllerError::BadCommand),
            Request::MoveLinear(p) => {
                let goal = self.pose(p)?;
                let tool = self.tool()?.to_string();
                let speed = self.tcp_speed_m_s;
                lock_twin(&self.twin)
                    .move_linear(&goal, &tool, speed)
                    .map(|_| Vec::new())
                    .map_err(Self::motion_error)
            }
            Request::MoveJoints(j) => {
                let q: Joints = joints_from_wire(j);
                // Where the move ends, by the controller's own (nominal) kinematics, as the
                // RAPID server's CalcRobT: the TCP of the tool set by TL, else the flange.
                if let Some(s) = &self.safety {
                    let frame = self.tool.clone().unwrap_or_else(|| "tool0".into());
                    let end = lock_twin(&self.twin)
                        .arm()
                        .forward(&q, &frame)
                        .map_err(|_| ControllerError::Unreachable)?;
                    if !s.contains(&end.translation.vector) {
                        return Err(ControllerError::OutsideWorkZone);
                    }
                }
                let f = self.joint_fraction;
                lock_twin(&self.twin)
                    .move_joints(&q, f)
                    .map(|_| Vec::new())
                    .map_err(Self::motion_error)
            }
            Request::GetPose => {
                let tool = self.tool()?.to_string();
                let p = lock_twin(&self.twin)
                    .reported_pose(&tool)
                    .map_err(|_| ControllerError::BadCommand)?;
                let w = WirePose::from_isometry(&p);
                Ok(w.pos_um.iter().chain(&w.quat_e6).copied().collect())
            }
            Request::GetJoints => Ok(joints_to_wire(&lock_twin(&self.twin).joints()).to_vec()),
            Request::BufferClear => {
                self.buffer.clear();
                self.via = None;
                Ok(vec![0])
            }
            Request::BufferLinear(p) | Request::BufferVia(p) | Request::BufferCircleEnd(p) => {
                let pose = self.pose(p)?;
                if self.buffer.len() >= BUFFER_CAPACITY {
                    return Err(ControllerError::BufferFull);
                }
                match r {
                    Request::BufferLinear(_) if self.via.is_none() => {
                        self.buffer.push(PathMove::Linear { to: pose })
                    }
                    Request::BufferVia(_) if self.via.is_none() => self.via = Some(pose),
                    Request::BufferCircleEnd(_) if self.via.is_some() => {
                        let via = self.via.take().expect("checked");
                        self.buffer.push(PathMove::Circular { via, to: pose })
                    }
                    _ => return Err(ControllerError::BadCommand),
                }
                Ok(vec![self.buffer.len() as i64])
            }
            Request::BufferRun => {
                if self.buffer.is_empty() || self.via.is_some() {
                    return Err(ControllerError::BadCommand);
                }
                let tool = self.tool()?.to_string();
                let speed = self.tcp_speed_m_s;
                let mut twin = lock_twin(&self.twin);
                let ink = twin
                    .run_path(&self.buffer, &tool, speed, INK_CONTACT_M)
                    .map_err(Self::motion_error)?;
                twin.set_ink(ink);
                Ok(Vec::new())
            }
        }
    }
}

impl Executor for TwinExecutor {
    fn execute(&mut self, r: &Request) -> std::result::Result<Vec<i64>, ControllerError> {
        self.run(r)
    }
}

/// A virtual controller of `twin`'s arm with its own `safety` limits (None: the arm's limits
/// only) and line `faults`, serving at `link`.
pub fn twin_controller(
    twin: SharedTwin,
    link: impl Into<std::path::PathBuf>,
    safety: Option<Safety>,
    faults: crate::hardware::FaultSpec,
) -> Result<crate::hardware::VirtualController> {
    Ok(crate::hardware::VirtualController::with_executor(
        Box::new(TwinExecutor::new(twin, safety)?),
        link,
        faults,
    ))
}
