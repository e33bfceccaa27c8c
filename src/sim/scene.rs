//! Scene files (`scenes/*.toml`): a cell as it really is (TRUE) and as its user measured it
//! (NOMINAL, the engine's starting point).
//!
//! Units are in the key names (`_m`, `_deg`, `_px`, `_dn` = grey levels of the 8-bit sensor).
//! Paths are relative to the scene file. Every table rejects unknown keys, and
//! [`Scene::validate`] checks every value's range, naming the key. The default cell is
//! `scenes/glue_cell.toml`.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use super::arm_dynamics::ServoSpec;
use crate::camera::{Cahvor, Intrinsics, Pinhole};
use crate::engine::{Target, TeachConfig};
use crate::error::{parse_toml, read_text, Error, Result};
use crate::robot::RobotErrorModel;

/// A whole cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Seed of every random draw of the twin unless the command line gives one.
    pub seed: u64,
    /// The robot.
    pub robot: RobotSpec,
    /// The stereo cameras, in the order the engine numbers them (CS_1, CS_2, ...).
    pub cameras: Vec<CameraSpec>,
    /// The table the fixture stands on.
    pub table: TableSpec,
    /// The fixture with its three cues.
    pub fixture: FixtureSpec,
    /// The part on the fixture.
    pub part: PartSpec,
    /// The blinking LED.
    pub led: LedSpec,
    /// The image sensor's noise.
    pub sensor: SensorSpec,
    /// Lighting.
    pub lighting: LightingSpec,
    /// Vibration of the camera support.
    pub vibration: VibrationSpec,
    /// Noise of the analytic sensor mode (no rendering).
    pub analytic: AnalyticSpec,
    /// The engine's parameters (`[teach]`; every key optional, see [`TeachConfig`]).
    #[serde(default)]
    pub teach: TeachConfig,
    /// The targets to teach, in path order (`[[targets]]`, in PF).
    #[serde(default)]
    pub targets: Vec<Target>,
    /// Where the file was read from (paths resolve against its folder).
    #[serde(skip)]
    pub path: PathBuf,
}

/// The robot and its end-effector.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// URDF file (relative to the scene).
    pub urdf: PathBuf,
    /// The real arm's errors: a TOML file (relative to the scene) with the keys of
    /// [`RobotErrorModel`].
    pub errors: PathBuf,
    /// Joint angles at the start (deg).
    pub home_joints_deg: [f64; 6],
    /// TRUE position of the LED in tool0 (m); the URDF's `led` frame is the NOMINAL one.
    pub led_true_m: [f64; 3],
    /// TRUE position of the tool tip in tool0 (m); the URDF's `tool_tip` frame is NOMINAL.
    pub tip_true_m: [f64; 3],
    /// The joint servos of the twin's arm (`[robot.servo]`, every key optional).
    #[serde(default)]
    pub servo: ServoSpec,
}

/// A pinhole pose and intrinsics as a user would give them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraPose {
    /// Camera centre in BF (m).
    pub position_m: [f64; 3],
    /// A point on the optical axis in BF (m).
    pub look_at_m: [f64; 3],
    /// Rotation about the optical axis from "image x horizontal" (deg).
    pub roll_deg: f64,
    /// Focal lengths (px).
    pub focal_px: [f64; 2],
    /// Principal point (px).
    pub principal_px: [f64; 2],
}

/// One camera: its TRUE model (with lens distortion) and the NOMINAL pinhole guess.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Name (used for file names).
    pub name: String,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Frame rate (frames/s).
    pub fps: f64,
    /// How the camera really is.
    #[serde(rename = "true")]
    pub truth: CameraPose,
    /// TRUE tilt of the distortion axis O from A, about the camera's x and y axes (deg).
    pub true_o_tilt_deg: [f64; 2],
    /// TRUE radial distortion `(r0, r1, r2)`.
    pub true_r: [f64; 3],
    /// What the user measured (no distortion known).
    pub nominal: CameraPose,
}

/// The table (a box whose top is at `top_z_m`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Centre of the top surface in BF (m).
    pub top_centre_m: [f64; 3],
    /// Length, width, thickness (m).
    pub size_m: [f64; 3],
    /// Linear RGB 0..1.
    pub rgb: [f64; 3],
}

/// The fixture: a plate carrying the part and three white cues.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureSpec {
    /// NOMINAL pose of PF on the table: position of its origin (m) and yaw about z (deg).
    pub nominal_position_m: [f64; 3],
    /// NOMINAL yaw (deg).
    pub nominal_yaw_deg: f64,
    /// Half-range of the random placement around the nominal pose (m, in x and y).
    pub placement_range_m: f64,
    /// Half-range of the random yaw (deg).
    pub placement_range_deg: f64,
    /// The plate: size (m) and its centre in PF (m).
    pub plate_size_m: [f64; 3],
    /// Plate centre in PF (m).
    pub plate_centre_pf_m: [f64; 3],
    /// Plate colour, linear RGB.
    pub plate_rgb: [f64; 3],
    /// Cue centres in PF (m), as designed (the cue plane is y = 0 of PF; scalene triangle).
    pub cues_pf_m: [[f64; 3]; 3],
    /// Cue radius (m).
    pub cue_radius_m: f64,
    /// Printing error of each cue's position (m, σ per axis in the plate's plane).
    pub cue_print_sigma_m: f64,
}

/// The part to process, defined in PF (its CAD frame is the fixture frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// Mesh file (OBJ, metres, PF), relative to the scene.
    pub mesh: PathBuf,
    /// Glue-path file (TOML), relative to the scene.
    pub glue_path: PathBuf,
    /// Colour, linear RGB.
    pub rgb: [f64; 3],
}

/// The blinking LED.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LedSpec {
    /// Radius of the lit dome (m).
    pub radius_m: f64,
    /// Blink period (frames); the phase is random per burst.
    pub period_frames: f64,
    /// Fraction of the period it is on.
    pub duty: f64,
    /// Colour when on (linear RGB, emissive).
    pub on_rgb: [f64; 3],
    /// Colour when off (linear RGB, lit like a surface).
    pub off_rgb: [f64; 3],
    /// Frames per burst.
    pub burst_frames: usize,
}

/// Sensor noise model: `σ² = read² + shot · signal`, quantised to 8 bits, saturating.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Read noise σ (grey levels).
    pub read_noise_dn: f64,
    /// Shot-noise variance per grey level of signal (dn² per dn = 1/gain).
    pub shot_noise_dn2_per_dn: f64,
    /// Saturation level (grey levels, ≤ 255).
    pub saturation_dn: f64,
}

/// Lighting of the cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingSpec {
    /// Direction towards the (distant) light in BF.
    pub direction: [f64; 3],
    /// Background colour where nothing is drawn (linear RGB).
    pub background_rgb: [f64; 3],
}

/// Vibration of the camera support, seen as image motion.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationSpec {
    /// Amplitude of the image jitter (px).
    pub amplitude_px: f64,
    /// Frequency of the vibration (Hz).
    pub frequency_hz: f64,
    /// Slow drift over a teach run (px).
    pub drift_px: f64,
}

/// The analytic sensor: detections made from projected truth plus noise matched to what the
/// detectors achieve on rendered frames (tests/sim_twin.rs measures those).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalyticSpec {
    /// σ of the LED centre per coordinate (px), beyond the burst's vibration.
    pub led_sigma_px: f64,
    /// σ of a cue centre per coordinate (px), beyond the frame's vibration.
    pub cue_sigma_px: f64,
}

fn vec3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl CameraPose {
    /// `camera_from_world` (x right, y down, z along the optical axis; world z up).
    pub fn camera_from_world(&self) -> Result<Isometry3<f64>> {
        let eye = vec3(&self.position_m);
        let z = vec3(&self.look_at_m) - eye;
        if z.norm() < 1e-6 {
            return Err(Error::InvalidArgument {
                name: "camera look_at_m".into(),
                message: "equals position_m".into(),
            });
        }
        let z = z.normalize();
        let x0 = z.cross(&Vector3::z());
        if x0.norm() < 1e-6 {
            return Err(Error::InvalidArgument {
                name: "camera look_at_m".into(),
                message: "the camera looks straight up or down; give a tilted view".into(),
            });
        }
        let x0 = x0.normalize();
        let y0 = z.cross(&x0);
        let (s, c) = self.roll_deg.to_radians().sin_cos();
        let (x, y) = (c * x0 + s * y0, -s * x0 + c * y0);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[
            x.transpose(),
            y.transpose(),
            z.transpose(),
        ]));
        let q = UnitQuaternion::from_rotation_matrix(&rot);
        Ok(Isometry3::from_parts(Translation3::from(-(q * eye)), q))
    }

    /// The pinhole camera.
    pub fn pinhole(&self) -> Result<Pinhole> {
        Ok(Pinhole {
            k: Intrinsics {
                fx: self.focal_px[0],
                fy: self.focal_px[1],
                cx: self.principal_px[0],
                cy: self.principal_px[1],
            },
            camera_from_world: self.camera_from_world()?,
        })
    }
}

impl CameraSpec {
    /// The TRUE CAHVOR model (ground truth: studies and tests only).
    pub fn true_model(&self) -> Result<Cahvor> {
        let pin = self.truth.pinhole()?;
        let mut m = Cahvor::from(pin.to_cahv());
        let r = pin.camera_from_world.rotation.inverse();
        let tilt = UnitQuaternion::from_euler_angles(
            self.true_o_tilt_deg[0].to_radians(),
            self.true_o_tilt_deg[1].to_radians(),
            0.0,
        );
        m.o = r * (tilt * Vector3::z());
        m.r = vec3(&self.true_r);
        m.validate()?;
        Ok(m)
    }

    /// The NOMINAL model the engine starts from: the measured pinhole, no distortion.
    pub fn nominal_model(&self) -> Result<Cahvor> {
        Ok(Cahvor::from(self.nominal.pinhole()?.to_cahv()))
    }
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let mut s: Scene = parse_toml(&text, path)?;
        s.path = path.to_path_buf();
        s.validate()?;
        Ok(s)
    }

    /// Reads a scene file with some of its numbers replaced: each `(key, value)` names a value
    /// by its dotted path (`teach.alpha`, `vibration.amplitude_px`, `teach.preplan_grid.0`,
    /// `cameras.1.true.position_m.2`); integers stay integers (rounded). An unknown key, or one
    /// that is not a number, is an error naming it; the result is validated as any scene.
    pub fn load_with(path: &Path, overrides: &[(String, f64)]) -> Result<Self> {
        if overrides.is_empty() {
            return Self::load(path);
        }
        let text = read_text(path)?;
        let mut doc: toml::Value = parse_toml(&text, path)?;
        // Keys the file leaves to their defaults are added (as floats first; as integers if
        // the scene wants an integer there).
        let mut added: Vec<Vec<String>> = Vec::new();
        for (key, value) in overrides {
            let bad = |message: String| Error::InvalidArgument {
                name: format!("scene key `{key}`"),
                message,
            };
            let parts: Vec<&str> = key.split('.').collect();
            let mut at = &mut doc;
            for (depth, part) in parts.iter().enumerate() {
                let last = depth + 1 == parts.len();
                at = match at {
                    toml::Value::Table(t) => {
                        if !t.contains_key(*part) {
                            let fresh = if last {
                                added.push(parts.iter().map(|p| p.to_string()).collect());
                                toml::Value::Float(*value)
                            } else {
                                toml::Value::Table(Default::default())
                            };
                            t.insert(part.to_string(), fresh);
                        }
                        t.get_mut(*part).expect("present")
                    }
                    toml::Value::Array(a) => {
                        let i: usize = part
                            .parse()
                            .map_err(|_| bad(format!("`{part}` is not an index")))?;
                        let n = a.len();
                        a.get_mut(i)
                            .ok_or_else(|| bad(format!("index {i} is past the {n} entries")))?
                    }
                    _ => return Err(bad(format!("`{part}` is inside a value"))),
                };
            }
            *at = match at {
                toml::Value::Integer(_) => toml::Value::Integer(value.round() as i64),
                toml::Value::Float(_) => toml::Value::Float(*value),
                other => return Err(bad(format!("is not a number (it is {})", other.type_str()))),
            };
        }
        let parse = |doc: toml::Value| -> Result<Scene> {
            doc.try_into().map_err(|e: toml::de::Error| Error::Parse {
                path: path.to_path_buf(),
                line: 0,
                message: e.message().to_string(),
            })
        };
        let mut s = match parse(doc.clone()) {
            Ok(s) => s,
            Err(first) if !added.is_empty() => {
                for parts in &added {
                    let mut at = &mut doc;
                    for p in parts {
                        at = at.get_mut(p.as_str()).expect("added above");
                    }
                    if let toml::Value::Float(f) = *at {
                        *at = toml::Value::Integer(f.round() as i64);
                    }
                }
                parse(doc).map_err(|_| first)?
            }
            Err(e) => return Err(e),
        };
        s.path = path.to_path_buf();
        s.validate()?;
        Ok(s)
    }

    /// A path given in the scene, resolved against the scene file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(p)
    }

    /// The targets to teach: the scene's `[[targets]]`, or, when it lists none, the ones
    /// extracted from the part's glue path (`[part] glue_path`) on its mesh (see
    /// [`crate::cad::extract_targets`]).
    pub fn teach_targets(&self) -> Result<Vec<Target>> {
        if !self.targets.is_empty() {
            return Ok(self.targets.clone());
        }
        let glue = crate::cad::GluePath::load(&self.resolve(&self.part.glue_path))?;
        let mesh = crate::cad::PartMesh::load(&self.resolve(&self.part.mesh), glue.unit)?;
        Ok(crate::cad::extract_targets(&mesh, &glue)?.targets)
    }

    /// The robot's error model (read from the file the scene names).
    pub fn robot_errors(&self) -> Result<RobotErrorModel> {
        RobotErrorModel::from_toml_file(&self.resolve(&self.robot.errors))
    }

    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, message: String| {
            Err(Error::InvalidArgument {
                name: format!("scene key `{key}`"),
                message,
            })
        };
        let finite = |key: &str, v: &[f64]| -> Result<()> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => bad(key, format!("{x} is not finite")),
                None => Ok(()),
            }
        };
        let in_range = |key: &str, x: f64, lo: f64, hi: f64| -> Result<()> {
            if x.is_finite() && x >= lo && x <= hi {
                Ok(())
            } else {
                bad(key, format!("{x} is outside {lo}..{hi}"))
            }
        };
        finite("robot.home_joints_deg", &self.robot.home_joints_deg)?;
        self.robot.servo.validate()?;
        for (k, v) in [
            ("robot.led_true_m", &self.robot.led_true_m),
            ("robot.tip_true_m", &self.robot.tip_true_m),
        ] {
            finite(k, v)?;
            if vec3(v).norm() > 0.5 {
                return bad(k, "is more than 0.5 m from tool0".into());
            }
        }
        if self.cameras.is_empty() {
            return bad(
                "cameras",
                "at least one camera is needed (two for stereo)".into(),
            );
        }
        for (i, c) in self.cameras.iter().enumerate() {
            let key = |k: &str| format!("cameras[{i}].{k}");
            in_range(&key("width"), c.width as f64, 16.0, 8192.0)?;
            in_range(&key("height"), c.height as f64, 16.0, 8192.0)?;
            in_range(&key("fps"), c.fps, 0.1, 1000.0)?;
            for (which, p) in [("true", &c.truth), ("nominal", &c.nominal)] {
                finite(&key(&format!("{which}.position_m")), &p.position_m)?;
                finite(&key(&format!("{which}.look_at_m")), &p.look_at_m)?;
                for f in p.focal_px {
                    in_range(&key(&format!("{which}.focal_px")), f, 10.0, 100000.0)?;
                }
                finite(&key(&format!("{which}.principal_px")), &p.principal_px)?;
                in_range(
                    &key(&format!("{which}.roll_deg")),
                    p.roll_deg,
                    -180.0,
                    180.0,
                )?;
                p.camera_from_world().map_err(|e| Error::InvalidArgument {
                    name: format!("scene key `{}`", key(which)),
                    message: e.to_string(),
                })?;
            }
            for t in c.true_o_tilt_deg {
                in_range(&key("true_o_tilt_deg"), t, -10.0, 10.0)?;
            }
            finite(&key("true_r"), &c.true_r)?;
            if c.true_r.iter().any(|r| r.abs() > 2.0) {
                return bad(&key("true_r"), format!("{:?} is outside ±2", c.true_r));
            }
        }
        finite("table.top_centre_m", &self.table.top_centre_m)?;
        for s in self.table.size_m {
            in_range("table.size_m", s, 0.01, 10.0)?;
        }
        let f = &self.fixture;
        finite("fixture.nominal_position_m", &f.nominal_position_m)?;
        in_range("fixture.nominal_yaw_deg", f.nominal_yaw_deg, -180.0, 180.0)?;
        in_range("fixture.placement_range_m", f.placement_range_m, 0.0, 0.5)?;
        in_range(
            "fixture.placement_range_deg",
            f.placement_range_deg,
            0.0,
            45.0,
        )?;
        for s in f.plate_size_m {
            in_range("fixture.plate_size_m", s, 0.001, 2.0)?;
        }
        in_range("fixture.cue_radius_m", f.cue_radius_m, 0.001, 0.1)?;
        in_range("fixture.cue_print_sigma_m", f.cue_print_sigma_m, 0.0, 0.005)?;
        for c in &f.cues_pf_m {
            finite("fixture.cues_pf_m", c)?;
        }
        let l = &self.led;
        in_range("led.radius_m", l.radius_m, 0.0005, 0.05)?;
        in_range("led.period_frames", l.period_frames, 1.5, 100.0)?;
        in_range("led.duty", l.duty, 0.05, 0.95)?;
        in_range(
            "led.burst_frames",
            l.burst_frames as f64,
            2.0,
            crate::vision::MAX_BURST_FRAMES as f64,
        )?;
        let s = &self.sensor;
        in_range("sensor.read_noise_dn", s.read_noise_dn, 0.0, 50.0)?;
        in_range(
            "sensor.shot_noise_dn2_per_dn",
            s.shot_noise_dn2_per_dn,
            0.0,
            10.0,
        )?;
        in_range("sensor.saturation_dn", s.saturation_dn, 1.0, 255.0)?;
        finite("lighting.direction", &self.lighting.direction)?;
        if vec3(&self.lighting.direction).norm() < 1e-9 {
            return bad("lighting.direction", "is zero".into());
        }
        let v = &self.vibration;
        in_range("vibration.amplitude_px", v.amplitude_px, 0.0, 5.0)?;
        in_range("vibration.frequency_hz", v.frequency_hz, 0.0, 1000.0)?;
        in_range("vibration.drift_px", v.drift_px, 0.0, 10.0)?;
        in_range(
            "analytic.led_sigma_px",
            self.analytic.led_sigma_px,
            0.0,
            10.0,
        )?;
        in_range(
            "analytic.cue_sigma_px",
            self.analytic.cue_sigma_px,
            0.0,
            10.0,
        )?;
        self.teach.validate()?;
        for (k, t) in self.targets.iter().enumerate() {
            t.validate()?;
            if self.targets[..k].iter().any(|o| o.id == t.id) {
                return bad("targets", format!("target id {:?} appears twice", t.id));
            }
        }
        Ok(())
    }
}
