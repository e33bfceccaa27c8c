//! Scene files (`scenes/*.toml`): the twin of a cell — its design (what its user measured,
//! NOMINAL, the engine's starting point: [`crate::design::CellDesign`]) and how it really is
//! (TRUE), with the sensor's noise, the lighting and the physics that only the twin has.
//!
//! A scene names its design file (`design = "glue_cell_design.toml"`) and adds the twin's keys
//! beside it: the two are merged table by table (the `[[cameras]]` entry by entry, in order),
//! and a key given in both is an error — the design is the one place for what the user
//! measured. A scene may also hold everything itself (no `design` key), or build on another
//! scene: `extends = "glue_cell.toml"` takes that scene whole (its design too) and lays this
//! file's keys over it, tables key by key, any other value (an array of tables too)
//! replaced.
//!
//! Units are in the key names (`_m`, `_deg`, `_px`, `_dn` = grey levels of the 8-bit sensor).
//! Paths are relative to the file that gives them. Every table rejects unknown keys, and
//! [`Scene::validate`] checks every value's range, naming the key. The default cell is
//! `scenes/glue_cell.toml` over `scenes/glue_cell_design.toml`.

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;

use super::arm_dynamics::ServoSpec;
use super::cue_cover::CueCoverSpec;
use super::optics::OpticsSpec;
use super::passer_by::PasserBySpec;
use super::scene_document::{
    apply_overrides, resolved_document, scene_digest, with_teach_defaults,
};
use crate::camera::Cahvor;
pub use crate::design::CameraPose;
pub use crate::design::DesignObstacle;
use crate::design::{
    bad, finite, in_range, CellDesign, DesignCamera, DesignFixture, DesignPart, DesignRobot,
    DesignTable,
};
use crate::engine::{Target, TeachConfig, ToolLed};
use crate::error::{parse_toml, read_text, Error, Result};
use crate::robot::RobotErrorModel;
use crate::vision::BlinkCode;

/// A whole cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The design file this scene is the twin of (relative to the scene), if it has one.
    #[serde(default)]
    pub design: Option<PathBuf>,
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
    /// Fixed boxes in the arm's reach (`[[obstacles]]`, as designed: see
    /// [`DesignObstacle`]); the twin draws the visible ones and counts every touch.
    #[serde(default)]
    pub obstacles: Vec<DesignObstacle>,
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
    /// Someone walking through the cameras' view now and then (`[passer_by]`, every key
    /// optional; by default nobody).
    #[serde(default)]
    pub passer_by: PasserBySpec,
    /// Glue or dust over part of a cue in some placements of the fixture (`[cue_cover]`,
    /// every key optional; none by default): [`CueCoverSpec`].
    #[serde(default)]
    pub cue_cover: CueCoverSpec,
    /// The cameras' lens: vignetting and the LED's bloom (`[optics]`, every key optional; by
    /// default an ideal lens).
    #[serde(default)]
    pub optics: OpticsSpec,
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
    /// [`RobotErrorModel`]; none, a perfect arm.
    #[serde(default)]
    pub errors: Option<PathBuf>,
    /// Joint angles at the start (deg).
    pub home_joints_deg: [f64; 6],
    /// TRUE position of the LED in tool0 (m); the URDF's `led` frame is the NOMINAL one.
    pub led_true_m: [f64; 3],
    /// TRUE position of the tool tip in tool0 (m); the URDF's `tool_tip` frame is NOMINAL.
    pub tip_true_m: [f64; 3],
    /// The tool's LEDs as designed (`[[robot.leds]]` of the design: frames and blink codes;
    /// none, one LED at the URDF's `led` frame).
    #[serde(default)]
    pub leds: Vec<ToolLed>,
    /// TRUE positions in tool0 (m) of the design's second and further LEDs, in its order
    /// (`led_true_m` is the first's); empty for a one-LED tool.
    #[serde(default)]
    pub more_leds_true_m: Vec<[f64; 3]>,
    /// The joint servos of the twin's arm (`[robot.servo]`, every key optional).
    #[serde(default)]
    pub servo: ServoSpec,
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
    /// How metallic the plate's surface is (0 dielectric: anodising, paint; 1 bare metal).
    /// Default 0.
    #[serde(default)]
    pub plate_metallic: f64,
    /// The plate's GGX roughness (0.02 polished .. 1 matte): below 0.6 it mirrors the lit LED
    /// (src/sim/led_reflection.rs). Default 1 (matte).
    #[serde(default = "matte")]
    pub plate_roughness: f64,
    /// Cue centres in PF (m), as designed: 3 to 6 on the cue plane y = 0 of PF, told apart by
    /// their distances (see `DesignFixture::cues_pf_m`).
    pub cues_pf_m: Vec<[f64; 3]>,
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
    /// Colour, linear RGB (a metal's specular colour too).
    pub rgb: [f64; 3],
    /// How metallic its surface is (1 bare or zinc-coated sheet steel, 0 painted). Default 0.
    #[serde(default)]
    pub metallic: f64,
    /// Its GGX roughness (0.02 polished .. 1 matte; rolled sheet steel 0.2–0.3): below 0.6 it
    /// mirrors the lit LED (src/sim/led_reflection.rs). Default 1 (matte).
    #[serde(default = "matte")]
    pub roughness: f64,
}

fn matte() -> f64 {
    1.0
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
    /// The LED's brightness as an unclipped sensor would record it (grey levels per unit of
    /// `on_rgb`): its own image clips at saturation, its mirror images on glossy surfaces are
    /// this times their reflectance, blurred. A real LED is many times brighter than the
    /// sensor's full scale. Default 0: no mirror images.
    #[serde(default)]
    pub radiance_dn: f64,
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
    /// A one-chip colour sensor: an RGGB Bayer mosaic, demosaiced bilinearly into the frames
    /// (the Flea2 of the paper). Default false (three full channels per pixel).
    #[serde(default)]
    pub bayer: bool,
    /// Coverage samples a render pixel (1, or 4 for 4× multisampling): with 1, a disc's rim
    /// is placed in the 2 × 2 supersampled render only to a half pixel of the render, and
    /// the cues' detected centres carry a bias of a few hundredths of a pixel that differs
    /// from placement to placement, which a real sensor integrating each pixel's area does
    /// not have (docs/findings.md, "The renderer's aliasing"). 4 halves the part of it that
    /// differs between the cameras (what moves a cue's depth), for about 70 % more time a
    /// rendered rehearsal on llvmpipe. Default 4; 1 is the faster, aliased render.
    #[serde(default = "default_antialias_samples")]
    pub antialias_samples: u32,
}

fn default_antialias_samples() -> u32 {
    4
}

/// Lighting of the cell.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightingSpec {
    /// Direction towards the (distant) light in BF.
    pub direction: [f64; 3],
    /// Background colour where nothing is drawn (linear RGB).
    pub background_rgb: [f64; 3],
    /// Frequency of the mains the room's lamps run on (Hz; they flicker at twice it).
    /// Default 50.
    #[serde(default = "default_mains_hz")]
    pub mains_hz: f64,
    /// How deeply the room light flickers: it is `1 + flicker_depth · sin(2π · 2 mains_hz · t)`
    /// of its mean at time t (the twin's clock), i.e. the "percent flicker"
    /// (max − min)/(max + min) of lighting standards. Magnetic-ballast fluorescent tubes,
    /// cheap LED drivers and metal-halide high-bays flicker 20–40 %. Default 0 (steady).
    /// The LED does not flicker (it is driven by its own supply).
    #[serde(default)]
    pub flicker_depth: f64,
    /// Each frame's exposure (s), over which the flicker is integrated; frames start every
    /// 1/fps s of the twin's clock (a free-running camera). Default 0.002.
    #[serde(default = "default_exposure_s")]
    pub exposure_s: f64,
    /// How strongly the glossy surfaces (the part's and the plate's `roughness` below 0.6)
    /// mirror the lamp at `direction`: 1 a lamp as bright as the diffuse light it gives
    /// implies (a physically based GGX highlight, still: it flickers with the room light but
    /// does not blink), 0 none. Default 1.
    #[serde(default = "default_glare")]
    pub glare: f64,
}

fn default_glare() -> f64 {
    1.0
}

fn default_mains_hz() -> f64 {
    50.0
}

fn default_exposure_s() -> f64 {
    0.002
}

impl LightingSpec {
    /// The room light's mean over the exposure of a frame starting at `t_s` (the twin's
    /// clock), relative to its mean over time: the integral of `1 + d sin(ω t)` over
    /// `[t, t + e]`, divided by `e`, is `1 + d (cos ω t − cos ω (t + e)) / (ω e)`.
    pub fn room_gain(&self, t_s: f64) -> f64 {
        if self.flicker_depth == 0.0 {
            return 1.0;
        }
        let omega = 2.0 * std::f64::consts::PI * 2.0 * self.mains_hz;
        let (a, b) = (omega * t_s, omega * (t_s + self.exposure_s));
        1.0 + self.flicker_depth * (a.cos() - b.cos()) / (b - a)
    }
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
    /// The dimmest mirror image of the LED the detector finds (its peak over the LED-off
    /// image, grey levels per channel of a white LED). Default 118: on the default scene's
    /// dark plate the rendered detector finds none below 110 and most above 125 (its rule that
    /// a light's mean stands a threshold above the image's median decides, with the burst's
    /// blink phase); tests/sim_twin.rs measures it.
    #[serde(default = "default_mirror_min_peak_dn")]
    pub mirror_min_peak_dn: f64,
    /// σ per coordinate (px) of a cue partly covered (`[cue_cover]`), instead of
    /// `cue_sigma_px`. Default: `cue_sigma_px`.
    #[serde(default)]
    pub covered_cue_sigma_px: Option<f64>,
    /// The share of a camera's bursts in which a partly covered cue is not found at all
    /// (0–1). Default 0.
    #[serde(default)]
    pub covered_cue_miss_rate: f64,
}

fn default_mirror_min_peak_dn() -> f64 {
    118.0
}

fn vec3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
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
    /// A digest of the scene file at `path`, its design and the files they name (16 hex
    /// digits): equal digests, the same cell. Studies record it so that trials of two scenes
    /// are never mixed.
    pub fn digest(path: &Path) -> Result<String> {
        scene_digest(path)
    }

    /// Reads and validates a scene file (merged with its design, if it names one).
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_with(path, &[])
    }

    /// Reads a scene file with some of its numbers replaced: each `(key, value)` names a value
    /// by its dotted path in the merged scene (`teach.alpha`, `vibration.amplitude_px`,
    /// `teach.preplan_grid.0`, `cameras.1.true.position_m.2`); integers stay integers
    /// (rounded). An unknown key, or one that is not a number, is an error naming it; the
    /// result is validated as any scene.
    pub fn load_with(path: &Path, overrides: &[(String, f64)]) -> Result<Self> {
        let text = read_text(path)?;
        let mut doc: toml::Value = parse_toml(&text, path)?;
        if overrides.is_empty() && doc.get("design").is_none() && doc.get("extends").is_none() {
            // Parsed straight from the text, so an error names its line.
            let mut s: Scene = parse_toml(&text, path)?;
            s.path = path.to_path_buf();
            s.validate()?;
            return Ok(s);
        }
        doc = resolved_document(path, doc, 0)?;
        if !overrides.is_empty() {
            with_teach_defaults(&mut doc)?;
        }
        let added = apply_overrides(&mut doc, overrides)?;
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
                // Keys the file left to their defaults were added as floats; the scene may
                // want integers there.
                for parts in &added {
                    // The path was walked when the key was added: tables by name, arrays
                    // by index.
                    let mut at = Some(&mut doc);
                    for p in parts {
                        at = at.and_then(|v| match v {
                            toml::Value::Array(a) => {
                                p.parse::<usize>().ok().and_then(|i| a.get_mut(i))
                            }
                            other => other.get_mut(p.as_str()),
                        });
                    }
                    if let Some(at) = at {
                        if let toml::Value::Float(f) = *at {
                            *at = toml::Value::Integer(f.round() as i64);
                        }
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

    /// The nominal twin of a design, for a dry run: the cell exactly as designed (TRUE =
    /// NOMINAL, no lens distortion, a perfect arm with the URDF's LED and tip), no noise and
    /// no vibration, seen through the analytic sensor. `led_true_m` and `tip_true_m` are the
    /// URDF's `led` and `tool_tip` frames in `tool0`.
    pub fn nominal_twin(design: &CellDesign) -> Result<Self> {
        let chain = crate::robot::SerialChain::from_urdf_file(&design.resolve(&design.robot.urdf))?;
        let q0 = [0.0; 6];
        let tool0 = chain.forward(&q0, "tool0")?;
        let in_tool0 = |frame: &str| -> Result<[f64; 3]> {
            let v = (tool0.inverse() * chain.forward(&q0, frame)?)
                .translation
                .vector;
            Ok([v.x, v.y, v.z])
        };
        let d = design;
        let f = &d.fixture;
        let s = Scene {
            design: Some(d.path.clone()),
            seed: 0,
            robot: RobotSpec {
                urdf: d.robot.urdf.clone(),
                errors: None,
                home_joints_deg: d.robot.home_joints_deg,
                led_true_m: in_tool0(&d.robot.tool_leds()[0].frame)?,
                tip_true_m: in_tool0("tool_tip")?,
                leds: d.robot.leds.clone(),
                more_leds_true_m: d
                    .robot
                    .tool_leds()
                    .iter()
                    .skip(1)
                    .map(|l| in_tool0(&l.frame))
                    .collect::<Result<Vec<_>>>()?,
                servo: ServoSpec::default(),
            },
            cameras: d
                .cameras
                .iter()
                .map(|c| CameraSpec {
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                    fps: c.fps,
                    truth: c.nominal.clone(),
                    true_o_tilt_deg: [0.0; 2],
                    true_r: [0.0; 3],
                    nominal: c.nominal.clone(),
                })
                .collect(),
            table: TableSpec {
                top_centre_m: d.table.top_centre_m,
                size_m: d.table.size_m,
                rgb: [0.4; 3],
            },
            fixture: FixtureSpec {
                nominal_position_m: f.nominal_position_m,
                nominal_yaw_deg: f.nominal_yaw_deg,
                placement_range_m: 0.0,
                placement_range_deg: 0.0,
                plate_size_m: f.plate_size_m,
                plate_centre_pf_m: f.plate_centre_pf_m,
                plate_rgb: [0.16; 3],
                plate_metallic: 0.0,
                plate_roughness: matte(),
                cues_pf_m: f.cues_pf_m.clone(),
                cue_radius_m: f.cue_radius_m,
                cue_print_sigma_m: 0.0,
            },
            part: PartSpec {
                mesh: d.part.mesh.clone(),
                glue_path: d.part.glue_path.clone(),
                rgb: [0.55; 3],
                metallic: 0.0,
                roughness: matte(),
            },
            obstacles: d.obstacles.clone(),
            led: LedSpec {
                radius_m: 0.003,
                period_frames: 3.0,
                duty: 0.5,
                on_rgb: [0.25, 1.0, 1.0],
                off_rgb: [0.1, 0.14, 0.14],
                burst_frames: 10,
                radiance_dn: 0.0,
            },
            sensor: SensorSpec {
                read_noise_dn: 0.0,
                shot_noise_dn2_per_dn: 0.0,
                saturation_dn: 255.0,
                bayer: false,
                antialias_samples: default_antialias_samples(),
            },
            lighting: LightingSpec {
                direction: [0.4, 0.3, 1.0],
                background_rgb: [0.3; 3],
                mains_hz: default_mains_hz(),
                flicker_depth: 0.0,
                exposure_s: default_exposure_s(),
                glare: default_glare(),
            },
            vibration: VibrationSpec {
                amplitude_px: 0.0,
                frequency_hz: 0.0,
                drift_px: 0.0,
            },
            analytic: AnalyticSpec {
                led_sigma_px: 0.0,
                cue_sigma_px: 0.0,
                mirror_min_peak_dn: default_mirror_min_peak_dn(),
                covered_cue_sigma_px: None,
                covered_cue_miss_rate: 0.0,
            },
            passer_by: PasserBySpec::default(),
            cue_cover: CueCoverSpec::default(),
            optics: OpticsSpec::default(),
            teach: d.teach.clone(),
            targets: d.targets.clone(),
            path: d.path.clone(),
        };
        s.validate()?;
        Ok(s)
    }

    /// A path given in the scene, resolved against the scene file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(p)
    }

    /// The targets to teach (see [`CellDesign::teach_targets`]).
    pub fn teach_targets(&self) -> Result<Vec<Target>> {
        self.design().teach_targets()
    }

    /// The cell's design as this scene holds it: its NOMINAL values only.
    pub fn design(&self) -> CellDesign {
        let f = &self.fixture;
        CellDesign {
            robot: DesignRobot {
                urdf: self.robot.urdf.clone(),
                home_joints_deg: self.robot.home_joints_deg,
                leds: self.robot.leds.clone(),
            },
            cameras: self
                .cameras
                .iter()
                .map(|c| DesignCamera {
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                    fps: c.fps,
                    nominal: c.nominal.clone(),
                })
                .collect(),
            table: DesignTable {
                top_centre_m: self.table.top_centre_m,
                size_m: self.table.size_m,
            },
            fixture: DesignFixture {
                nominal_position_m: f.nominal_position_m,
                nominal_yaw_deg: f.nominal_yaw_deg,
                plate_size_m: f.plate_size_m,
                plate_centre_pf_m: f.plate_centre_pf_m,
                cues_pf_m: f.cues_pf_m.clone(),
                cue_radius_m: f.cue_radius_m,
            },
            part: DesignPart {
                mesh: self.part.mesh.clone(),
                glue_path: self.part.glue_path.clone(),
            },
            obstacles: self.obstacles.clone(),
            teach: self.teach.clone(),
            targets: self.targets.clone(),
            path: self.path.clone(),
        }
    }

    /// How each of the tool's LEDs blinks in the twin, in the design's order: the first as
    /// `[led]` says, the others with their design's codes.
    pub fn led_blinks(&self) -> Vec<BlinkCode> {
        let first = BlinkCode {
            period_frames: self.led.period_frames,
            duty: self.led.duty,
        };
        std::iter::once(first)
            .chain(
                self.robot
                    .leds
                    .iter()
                    .skip(1)
                    .map(|l| l.blink.unwrap_or(first)),
            )
            .collect()
    }

    /// Whether `frame` is one of the tool's LED frames (the design's, or the URDF's `led`).
    pub fn is_led_frame(&self, frame: &str) -> bool {
        if self.robot.leds.is_empty() {
            frame == "led"
        } else {
            self.robot.leds.iter().any(|l| l.frame == frame)
        }
    }

    /// The robot's error model (read from the file the scene names).
    pub fn robot_errors(&self) -> Result<RobotErrorModel> {
        match &self.robot.errors {
            Some(p) => RobotErrorModel::from_toml_file(&self.resolve(p)),
            None => Ok(RobotErrorModel::default()),
        }
    }

    /// Checks every value's range; the error names the key. The design's values are checked
    /// by [`CellDesign::validate`], the twin's here.
    pub fn validate(&self) -> Result<()> {
        let design = self.design();
        design.validate()?;
        self.robot.servo.validate()?;
        let mut true_places = vec![
            ("robot.led_true_m".to_string(), self.robot.led_true_m),
            ("robot.tip_true_m".to_string(), self.robot.tip_true_m),
        ];
        for (i, p) in self.robot.more_leds_true_m.iter().enumerate() {
            true_places.push((format!("robot.more_leds_true_m[{i}]"), *p));
        }
        for (k, v) in &true_places {
            finite(k, v)?;
            if vec3(v).norm() > 0.5 {
                return bad(k, "is more than 0.5 m from tool0".into());
            }
        }
        let leds = design.robot.tool_leds();
        if self.robot.more_leds_true_m.len() + 1 != leds.len() {
            return bad(
                "robot.more_leds_true_m",
                format!(
                    "gives {} true LED places beside led_true_m, for a tool of {} LEDs \
                     (robot.leds): one for each LED after the first",
                    self.robot.more_leds_true_m.len(),
                    leds.len()
                ),
            );
        }
        if let Some(b) = leds[0].blink {
            if b.period_frames != self.led.period_frames || b.duty != self.led.duty {
                return bad(
                    "led.period_frames",
                    format!(
                        "the twin's LED blinks {}:{} (led.period_frames, led.duty), the design's \
                         first LED {}:{} (robot.leds[0].blink): they must agree",
                        self.led.period_frames, self.led.duty, b.period_frames, b.duty
                    ),
                );
            }
        }
        for (i, c) in self.cameras.iter().enumerate() {
            let key = |k: &str| format!("cameras[{i}].{k}");
            c.truth.validate(&key("true"))?;
            for t in c.true_o_tilt_deg {
                in_range(&key("true_o_tilt_deg"), t, -10.0, 10.0)?;
            }
            finite(&key("true_r"), &c.true_r)?;
            if c.true_r.iter().any(|r| r.abs() > 2.0) {
                return bad(&key("true_r"), format!("{:?} is outside ±2", c.true_r));
            }
        }
        // As the design's nominal places (CellDesign::validate): the real cameras too.
        let placed: Vec<(&str, [f64; 3])> = self
            .cameras
            .iter()
            .map(|c| (c.name.as_str(), c.truth.position_m))
            .collect();
        crate::design::check_baseline(&placed, |i| format!("cameras[{i}].true.position_m"))?;
        let f = &self.fixture;
        in_range("fixture.placement_range_m", f.placement_range_m, 0.0, 0.5)?;
        in_range(
            "fixture.placement_range_deg",
            f.placement_range_deg,
            0.0,
            45.0,
        )?;
        in_range("fixture.cue_print_sigma_m", f.cue_print_sigma_m, 0.0, 0.005)?;
        in_range("fixture.plate_metallic", f.plate_metallic, 0.0, 1.0)?;
        in_range("fixture.plate_roughness", f.plate_roughness, 0.02, 1.0)?;
        in_range("part.metallic", self.part.metallic, 0.0, 1.0)?;
        in_range("part.roughness", self.part.roughness, 0.02, 1.0)?;
        let l = &self.led;
        in_range("led.radius_m", l.radius_m, 0.0005, 0.05)?;
        in_range("led.period_frames", l.period_frames, 1.5, 100.0)?;
        in_range("led.duty", l.duty, 0.05, 0.95)?;
        in_range("led.radiance_dn", l.radiance_dn, 0.0, 1e6)?;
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
        if !super::gpu::RENDER_SAMPLE_COUNTS.contains(&s.antialias_samples) {
            return bad(
                "sensor.antialias_samples",
                format!("{} samples a pixel: 1 or 4", s.antialias_samples),
            );
        }
        in_range("lighting.mains_hz", self.lighting.mains_hz, 1.0, 1000.0)?;
        in_range(
            "lighting.flicker_depth",
            self.lighting.flicker_depth,
            0.0,
            0.95,
        )?;
        in_range("lighting.exposure_s", self.lighting.exposure_s, 1e-6, 1.0)?;
        in_range("lighting.glare", self.lighting.glare, 0.0, 100.0)?;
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
            "analytic.mirror_min_peak_dn",
            self.analytic.mirror_min_peak_dn,
            0.0,
            1e6,
        )?;
        in_range(
            "analytic.cue_sigma_px",
            self.analytic.cue_sigma_px,
            0.0,
            10.0,
        )?;
        if let Some(s) = self.analytic.covered_cue_sigma_px {
            in_range("analytic.covered_cue_sigma_px", s, 0.0, 10.0)?;
        }
        in_range(
            "analytic.covered_cue_miss_rate",
            self.analytic.covered_cue_miss_rate,
            0.0,
            1.0,
        )?;
        self.passer_by.validate()?;
        self.cue_cover.validate()?;
        self.optics.validate()
    }
}
