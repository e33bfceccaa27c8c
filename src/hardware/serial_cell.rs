//! The hardware [`Cell`]: the engine's moves and queries as protocol requests to the ABB
//! controller (through [`ControllerClient`]), frames from a [`CameraSource`]. It holds no
//! ground truth: the controller reports joints, and its nominal kinematics (the same URDF as
//! the engine's) turn them into poses.

use std::path::PathBuf;

use image::RgbImage;
use nalgebra::{Isometry3, Vector2};

use super::cameras::{record_burst, CameraSource};
use super::client::{ControllerClient, LinkStats};
use super::message::{joints_from_wire, joints_to_wire, Request, WireJoints, WirePose};
use crate::engine::{Cell, CellSetup, PathMove, PixelWindow};
use crate::error::{Error, Result};
use crate::robot::{Joints, OpwArm};
use crate::vision::BlinkCode;

/// The TCP speed the controller is first told (m/s), until the engine asks for another.
const INITIAL_TCP_SPEED_M_S: f64 = 0.05;

/// A cell driven over the serial protocol.
pub struct SerialCell {
    client: ControllerClient,
    cameras: Box<dyn CameraSource>,
    setup: CellSetup,
    arm: OpwArm,
    tool: Option<String>,
    speed: Option<(i64, i64)>,
    joints: Option<Joints>,
    recording: Option<Recording>,
}

/// Where a recorded run goes: the bursts (next index per camera) and the controller log.
struct Recording {
    dir: PathBuf,
    next_burst: Vec<usize>,
    log: std::fs::File,
}

/// One exchange of a recorded run (`controller.jsonl`): the request as text, and the
/// controller's `OK` values or `ER` code.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordedExchange {
    /// The request's code and arguments (`ML 512000 ...`).
    pub request: String,
    /// The `OK` reply's values (empty for a motion's `DN`).
    #[serde(default)]
    pub reply: Vec<i64>,
    /// The `ER` code, if refused.
    #[serde(default)]
    pub error: Option<i64>,
}

/// The file of a recorded run's controller exchanges, in its recording folder.
pub const CONTROLLER_LOG: &str = "controller.jsonl";

impl std::fmt::Debug for SerialCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialCell")
            .field("client", &self.client)
            .finish()
    }
}

impl SerialCell {
    /// The cell of a connected controller, its cameras, and what the engine may know
    /// (`setup`, the controller's nominal `arm`).
    pub fn new(
        client: ControllerClient,
        cameras: Box<dyn CameraSource>,
        setup: CellSetup,
        arm: OpwArm,
    ) -> Self {
        SerialCell {
            client,
            cameras,
            setup,
            arm,
            tool: None,
            speed: None,
            joints: None,
            recording: None,
        }
    }

    /// Also writes every captured burst into `dir` (the replay layout) and every exchange
    /// with the controller into `dir/controller.jsonl`, to re-run the run offline (replay
    /// cameras and `virtual-controller --replay`).
    pub fn record_to(mut self, dir: PathBuf) -> Result<Self> {
        std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
            path: dir.clone(),
            source: e,
        })?;
        let path = dir.join(CONTROLLER_LOG);
        let log = std::fs::File::create(&path).map_err(|e| Error::Io { path, source: e })?;
        self.recording = Some(Recording {
            next_burst: vec![0; self.setup.cameras.len()],
            dir,
            log,
        });
        Ok(self)
    }

    /// A request, recorded when recording (the line flushed as it is written).
    fn call(&mut self, r: &Request) -> Result<Vec<i64>> {
        let result = self.client.request(r);
        if let Some(rec) = &mut self.recording {
            use std::io::Write as _;
            let entry = RecordedExchange {
                request: super::message::request_text(r),
                reply: result.as_ref().map(|v| v.clone()).unwrap_or_default(),
                error: match &result {
                    Err(Error::Controller { code, .. }) => Some(*code),
                    _ => None,
                },
            };
            // A link failure (no reply at all) is not an exchange: nothing to replay.
            if result.is_ok() || entry.error.is_some() {
                let mut line = serde_json::to_string(&entry).expect("serialises");
                line.push('\n');
                rec.log
                    .write_all(line.as_bytes())
                    .and_then(|_| rec.log.flush())
                    .map_err(|e| Error::Io {
                        path: rec.dir.join(CONTROLLER_LOG),
                        source: e,
                    })?;
            }
        }
        result
    }

    /// The link's statistics.
    pub fn link_stats(&self) -> LinkStats {
        self.client.stats()
    }

    /// Tells the controller the tool whose TCP is `frame` (its pose in tool0), if it changed.
    fn use_tool(&mut self, frame: &str) -> Result<()> {
        if self.tool.as_deref() == Some(frame) {
            return Ok(());
        }
        let q0 = [0.0; 6];
        let tool0_from_tcp =
            self.arm.forward(&q0, "tool0")?.inverse() * self.arm.forward(&q0, frame)?;
        self.call(&Request::SetTool(WirePose::from_isometry(&tool0_from_tcp)))?;
        self.tool = Some(frame.to_string());
        Ok(())
    }

    /// Tells the controller the speeds, if they changed (TCP m/s, joint fraction).
    fn use_speed(&mut self, tcp_m_s: Option<f64>, joint_fraction: Option<f64>) -> Result<()> {
        use crate::robot::controller_resolution::{fraction_counts, speed_counts};
        let (cur_v, cur_f) = self
            .speed
            .unwrap_or((speed_counts(INITIAL_TCP_SPEED_M_S), fraction_counts(0.1)));
        let v = tcp_m_s.map_or(cur_v, speed_counts);
        let f = joint_fraction.map_or(cur_f, fraction_counts);
        if self.speed == Some((v, f)) {
            return Ok(());
        }
        self.call(&Request::SetSpeed {
            tcp_dmm_s: v,
            joint_permille: f,
        })?;
        self.speed = Some((v, f));
        Ok(())
    }

    fn record(&mut self, cam: usize, frames: &[RgbImage]) -> Result<()> {
        if let Some(rec) = &mut self.recording {
            let name = &self.setup.cameras[cam].name;
            let bayer = self.cameras.bayer(cam);
            record_burst(&rec.dir, name, rec.next_burst[cam], frames, bayer)?;
            rec.next_burst[cam] += 1;
        }
        Ok(())
    }
}

impl Cell for SerialCell {
    fn setup(&self) -> &CellSetup {
        &self.setup
    }

    fn arm(&self) -> &OpwArm {
        &self.arm
    }

    fn joints(&mut self) -> Result<Joints> {
        if let Some(q) = self.joints {
            return Ok(q);
        }
        let v = self.call(&Request::GetJoints)?;
        let w: WireJoints = v.as_slice().try_into().map_err(|_| Error::Link {
            port: self.client.port_name(),
            message: format!("the joints reply has {} values, not 6", v.len()),
        })?;
        let q = joints_from_wire(&w);
        self.joints = Some(q);
        Ok(q)
    }

    fn move_joints(&mut self, q: &Joints, speed_fraction: f64) -> Result<()> {
        self.arm.chain.check_limits(q)?;
        self.use_speed(None, Some(speed_fraction))?;
        self.joints = None;
        self.call(&Request::MoveJoints(joints_to_wire(q)))?;
        Ok(())
    }

    fn move_linear(&mut self, goal: &Isometry3<f64>, frame: &str, speed_m_s: f64) -> Result<()> {
        self.use_tool(frame)?;
        self.use_speed(Some(speed_m_s), None)?;
        self.joints = None;
        self.call(&Request::MoveLinear(WirePose::from_isometry(goal)))?;
        Ok(())
    }

    fn run_path(&mut self, moves: &[PathMove], frame: &str, speed_m_s: f64) -> Result<()> {
        self.use_tool(frame)?;
        self.use_speed(Some(speed_m_s), None)?;
        self.call(&Request::BufferClear)?;
        let mut count = 0;
        for m in moves {
            let adds = match m {
                PathMove::Linear { to } => vec![Request::BufferLinear(WirePose::from_isometry(to))],
                PathMove::Circular { via, to } => vec![
                    Request::BufferVia(WirePose::from_isometry(via)),
                    Request::BufferCircleEnd(WirePose::from_isometry(to)),
                ],
            };
            for a in &adds {
                let v = self.call(a)?;
                if !matches!(a, Request::BufferVia(_)) {
                    count += 1;
                    if v.first() != Some(&count) {
                        return Err(Error::Link {
                            port: self.client.port_name(),
                            message: format!(
                                "the controller's path buffer holds {v:?} moves, expected {count}"
                            ),
                        });
                    }
                }
            }
        }
        self.joints = None;
        self.call(&Request::BufferRun)?;
        Ok(())
    }

    fn capture_burst(&mut self, cam: usize) -> Result<Vec<RgbImage>> {
        let frames = self.cameras.capture_burst(cam)?;
        self.record(cam, &frames)?;
        Ok(frames)
    }

    fn observe_leds(&mut self, cam: usize) -> Result<Vec<Vector2<f64>>> {
        if self.recording.is_some() {
            let bayer = self.cameras.bayer(cam);
            return crate::engine::leds_in_burst(&self.capture_burst(cam)?, bayer);
        }
        self.cameras.observe_leds(cam)
    }

    fn observe_leds_in(&mut self, cam: usize, window: &PixelWindow) -> Result<Vec<Vector2<f64>>> {
        // A recording keeps whole bursts, for replay with any window.
        if self.recording.is_some() {
            return self.observe_leds(cam);
        }
        self.cameras.observe_leds_in(cam, window)
    }

    fn observe_coded_leds_in(
        &mut self,
        cam: usize,
        window: Option<&PixelWindow>,
        codes: &[BlinkCode],
    ) -> Result<Vec<Vec<Vector2<f64>>>> {
        // A recording keeps whole bursts, for replay with any window.
        if self.recording.is_some() {
            let bayer = self.cameras.bayer(cam);
            return crate::engine::coded_leds_in_burst(&self.capture_burst(cam)?, bayer, codes);
        }
        self.cameras.observe_coded_leds_in(cam, window, codes)
    }

    fn observe_cues(&mut self, cam: usize, max_cues: usize) -> Result<Vec<Vector2<f64>>> {
        if self.recording.is_some() {
            return Ok(crate::engine::cues_in_burst(
                &self.capture_burst(cam)?,
                max_cues,
            ));
        }
        self.cameras.observe_cues(cam, max_cues)
    }

    fn stop(&mut self) -> Result<()> {
        self.joints = None;
        self.call(&Request::Stop).map(|_| ())
    }
}
