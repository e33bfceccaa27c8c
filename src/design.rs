//! The cell's design (`scenes/*_design.toml`): what the user of a cell measured or chose —
//! the robot's URDF and clear pose, each camera's NOMINAL pinhole, the table, the fixture's
//! nominal placement and its cue triangle, the part's mesh and glue path, the targets and the
//! engine's `[teach]` parameters. No TRUE value lives here: a live cell (`run --hardware`) reads
//! only this, and the twin's scene file names a design and adds the truth, the noise and the
//! physics beside it ([`crate::sim::Scene`]).
//!
//! Units are in the key names; paths are relative to the design file; every table rejects
//! unknown keys, so a scene file given where a design is expected is refused at its first
//! TRUE key.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::camera::{Intrinsics, Pinhole};
use crate::engine::{CameraSetup, CellSetup, SetupBox, Target, TeachConfig, ToolLed};
use crate::error::{parse_toml, read_text, Error, Result};

/// The least distance between two cameras' centres (m): a stereo pair this close has
/// almost no depth (at 1 m, 800 px focal length and 0.1 px of disparity noise, 10 mm of
/// baseline gives 12 mm of depth noise).
pub const MIN_BASELINE_M: f64 = 0.01;

/// A cell as its user designed and measured it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellDesign {
    /// The robot.
    pub robot: DesignRobot,
    /// The cameras, in the order the engine numbers them (CS_1, CS_2, ...).
    pub cameras: Vec<DesignCamera>,
    /// The table the fixture stands on.
    pub table: DesignTable,
    /// The fixture and its three cues.
    pub fixture: DesignFixture,
    /// The part on the fixture.
    pub part: DesignPart,
    /// Fixed things in the arm's reach that the engine keeps every move clear of
    /// (`[[obstacles]]`, boxes in BF): camera posts, clamps, keep-out zones. None by default.
    #[serde(default)]
    pub obstacles: Vec<DesignObstacle>,
    /// The engine's parameters (`[teach]`; every key optional, see [`TeachConfig`]).
    #[serde(default)]
    pub teach: TeachConfig,
    /// The targets to teach, in path order (`[[targets]]`, in PF); none: from the glue path.
    #[serde(default)]
    pub targets: Vec<Target>,
    /// Where the file was read from (its paths resolve against its folder).
    #[serde(skip)]
    pub path: PathBuf,
}

/// The robot as designed: its kinematics and where it waits clear of the cameras' view.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignRobot {
    /// URDF file with the nominal LED frames (`led` by default) and `tool_tip` (relative to
    /// the file).
    pub urdf: PathBuf,
    /// The clear pose, where the arm hides no cue (deg).
    pub home_joints_deg: [f64; 6],
    /// The tool's LEDs (`[[robot.leds]]`), each a frame of the URDF and, when the tool has
    /// more than one, the blink code that tells it apart. None given: one LED at the URDF's
    /// `led` frame, blinking with any code. See [`DesignRobot::tool_leds`].
    #[serde(default)]
    pub leds: Vec<ToolLed>,
}

/// The most LEDs a tool may carry: each is looked for in every burst, and the blink codes
/// that tell them apart in a 10-frame burst are few.
pub const MAX_TOOL_LEDS: usize = 4;

/// Two LEDs' blink periods must differ by at least this (frames): periods of 3 and 5 frames
/// at half duty are told apart in a 10-frame burst (tests/vision_led.rs); one period at two
/// phases is not, since the blink is not synchronised with the cameras.
pub const MIN_BLINK_PERIOD_DIFFERENCE_FRAMES: f64 = 2.0;

/// A tool's LEDs as `[[robot.leds]]` lists them (`given`), or, when it lists none, one LED at
/// the URDF's `led` frame with no code.
pub fn tool_leds(given: &[ToolLed]) -> Vec<ToolLed> {
    if given.is_empty() {
        vec![ToolLed {
            frame: "led".into(),
            blink: None,
        }]
    } else {
        given.to_vec()
    }
}

impl DesignRobot {
    /// The tool's LEDs, the first the one the preplan aims and the repeat checks: the
    /// `[[robot.leds]]` given, or one LED at the URDF's `led` frame with no code.
    pub fn tool_leds(&self) -> Vec<ToolLed> {
        tool_leds(&self.leds)
    }

    /// Refuses LEDs that cannot be told apart: more than [`MAX_TOOL_LEDS`], a frame named
    /// twice, a second LED without a blink code, a code out of range, or two periods closer
    /// than [`MIN_BLINK_PERIOD_DIFFERENCE_FRAMES`].
    pub fn validate_leds(&self) -> Result<()> {
        let leds = &self.leds;
        if leds.len() > MAX_TOOL_LEDS {
            return bad(
                "robot.leds",
                format!("{} LEDs: a tool may carry 1 to {MAX_TOOL_LEDS}", leds.len()),
            );
        }
        for (i, l) in leds.iter().enumerate() {
            let key = |k: &str| format!("robot.leds[{i}].{k}");
            if l.frame.is_empty() {
                return bad(&key("frame"), "an LED needs its URDF frame's name".into());
            }
            if leds[..i].iter().any(|o| o.frame == l.frame) {
                return bad(&key("frame"), format!("{:?} names two LEDs", l.frame));
            }
            match &l.blink {
                None if leds.len() > 1 => {
                    return bad(
                        &key("blink"),
                        format!(
                            "the tool has {} LEDs: each needs a blink code \
                             (`blink = {{ period_frames = 3.0, duty = 0.5 }}`) to be told apart",
                            leds.len()
                        ),
                    )
                }
                None => {}
                Some(b) => {
                    in_range(&key("blink.period_frames"), b.period_frames, 1.5, 1000.0)?;
                    in_range(&key("blink.duty"), b.duty, 0.05, 0.95)?;
                    for (j, o) in leds[..i].iter().enumerate() {
                        let Some(ob) = &o.blink else { continue };
                        if (ob.period_frames - b.period_frames).abs()
                            < MIN_BLINK_PERIOD_DIFFERENCE_FRAMES
                        {
                            return bad(
                                &key("blink.period_frames"),
                                format!(
                                    "{} frames is within {MIN_BLINK_PERIOD_DIFFERENCE_FRAMES} \
                                     frames of robot.leds[{j}]'s {}: the two would be confused",
                                    b.period_frames, ob.period_frames
                                ),
                            );
                        }
                    }
                }
            }
        }
        Ok(())
    }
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

/// One camera as designed: its image and the NOMINAL pinhole its user measured.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignCamera {
    /// Name (used for file names).
    pub name: String,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Frame rate (frames/s).
    pub fps: f64,
    /// What the user measured (no distortion known).
    pub nominal: CameraPose,
}

/// The table: a box whose top carries the fixture.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignTable {
    /// Centre of the top surface in BF (m); its z is the floor the engine's rays meet.
    pub top_centre_m: [f64; 3],
    /// Length, width, thickness (m).
    pub size_m: [f64; 3],
}

/// The fixture as designed: its nominal placement, its plate and its three cues.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFixture {
    /// NOMINAL position of PF's origin on the table (BF, m).
    pub nominal_position_m: [f64; 3],
    /// NOMINAL yaw of PF about BF z (deg).
    pub nominal_yaw_deg: f64,
    /// The plate's size (m).
    pub plate_size_m: [f64; 3],
    /// The plate's centre in PF (m).
    pub plate_centre_pf_m: [f64; 3],
    /// Cue centres in PF (m), as designed: three to six ([`crate::engine::MIN_CUES`] to
    /// [`crate::engine::MAX_CUES`]), all on the cue plane y = 0 of PF, placed so that their
    /// distances tell them apart (no relabelling of the cues keeps every distance within
    /// `teach.min_side_difference_m`; three cues: a scalene triangle).
    pub cues_pf_m: Vec<[f64; 3]>,
    /// Cue radius (m).
    pub cue_radius_m: f64,
}

/// The part to process, defined in PF (its CAD frame is the fixture frame).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignPart {
    /// Mesh file (OBJ or STL, in the glue path's unit, PF), relative to the file.
    pub mesh: PathBuf,
    /// Glue-path file (TOML), relative to the file.
    pub glue_path: PathBuf,
}

/// A box in the cell the arm must keep clear of (BF): something solid (drawn by the twin), or
/// a keep-out zone that nothing marks (`visible = false`; the twin still counts a touch).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignObstacle {
    /// Its name, for errors and reports ("camera post").
    pub name: String,
    /// Its centre in BF (m).
    pub centre_m: [f64; 3],
    /// Its size along its own x, y, z (m).
    pub size_m: [f64; 3],
    /// Its turn about BF's z (deg). Default 0.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Whether it is a solid thing the cameras see (true, the default) or a keep-out zone.
    #[serde(default = "default_true")]
    pub visible: bool,
}

fn default_true() -> bool {
    true
}

impl DesignObstacle {
    /// The box's centre pose (BF, m).
    pub fn bf_from_box(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(vec3(&self.centre_m)),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_deg.to_radians()),
        )
    }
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

    /// Checks the pose's numbers; errors name `key` (e.g. `cameras[0].nominal`).
    pub fn validate(&self, key: &str) -> Result<()> {
        finite(&format!("{key}.position_m"), &self.position_m)?;
        finite(&format!("{key}.look_at_m"), &self.look_at_m)?;
        for f in self.focal_px {
            in_range(&format!("{key}.focal_px"), f, 10.0, 100000.0)?;
        }
        finite(&format!("{key}.principal_px"), &self.principal_px)?;
        in_range(&format!("{key}.roll_deg"), self.roll_deg, -180.0, 180.0)?;
        self.camera_from_world()
            .map(|_| ())
            .map_err(|e| Error::InvalidArgument {
                name: format!("key `{key}`"),
                message: e.to_string(),
            })
    }
}

impl DesignFixture {
    /// The fixture's nominal placement (PF → BF): at `nominal_position_m`, turned by
    /// `nominal_yaw_deg` about BF z, PF's y up (BF z).
    pub fn nominal_bf_from_pf(&self) -> Isometry3<f64> {
        fixture_placement(&self.nominal_position_m, self.nominal_yaw_deg)
    }
}

/// A fixture placement on the level table (PF → BF): PF's origin at `position_m` (BF, m),
/// turned by `yaw_deg` about BF z, PF's y up (BF z).
pub fn fixture_placement(position_m: &[f64; 3], yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec3(position_m)),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    )
}

/// Refuses two cameras whose centres (`(name, BF position in m)`, in the file's order) are
/// closer than [`MIN_BASELINE_M`]; `key(i)` is the key of camera i's position, for the error.
pub(crate) fn check_baseline(
    cameras: &[(&str, [f64; 3])],
    key: impl Fn(usize) -> String,
) -> Result<()> {
    for (i, (name, at)) in cameras.iter().enumerate() {
        for (other, there) in &cameras[..i] {
            let d = (Vector3::from(*at) - Vector3::from(*there)).norm();
            if d < MIN_BASELINE_M {
                return bad(
                    &key(i),
                    format!(
                        "camera {name:?} is {:.1} mm from camera {other:?}: triangulation needs \
                         cameras at least {} mm apart (the paper's baseline is 150 mm)",
                        d * 1e3,
                        MIN_BASELINE_M * 1e3
                    ),
                );
            }
        }
    }
    Ok(())
}

/// An error naming `key` of a design or scene file.
pub(crate) fn bad<T>(key: &str, message: String) -> Result<T> {
    Err(Error::InvalidArgument {
        name: format!("key `{key}`"),
        message,
    })
}

/// `v` has no NaN or infinity, else an error naming `key`.
pub(crate) fn finite(key: &str, v: &[f64]) -> Result<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => bad(key, format!("{x} is not finite")),
        None => Ok(()),
    }
}

/// `x` is finite and within `lo..=hi`, else an error naming `key`.
pub(crate) fn in_range(key: &str, x: f64, lo: f64, hi: f64) -> Result<()> {
    if x.is_finite() && x >= lo && x <= hi {
        Ok(())
    } else {
        bad(key, format!("{x} is outside {lo}..{hi}"))
    }
}

impl CellDesign {
    /// Reads and validates a design file; errors name the file and line, or the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let mut d: CellDesign = parse_toml(&text, path)?;
        d.path = path.to_path_buf();
        d.validate()?;
        Ok(d)
    }

    /// A path given in the design, resolved against the design file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(p)
    }

    /// Checks every value's range; the error names the key.
    pub fn validate(&self) -> Result<()> {
        finite("robot.home_joints_deg", &self.robot.home_joints_deg)?;
        self.robot.validate_leds()?;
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
            c.nominal.validate(&key("nominal"))?;
            if self.cameras[..i].iter().any(|o| o.name == c.name) {
                return bad(&key("name"), format!("{:?} names two cameras", c.name));
            }
        }
        let placed: Vec<(&str, [f64; 3])> = self
            .cameras
            .iter()
            .map(|c| (c.name.as_str(), c.nominal.position_m))
            .collect();
        check_baseline(&placed, |i| format!("cameras[{i}].nominal.position_m"))?;
        finite("table.top_centre_m", &self.table.top_centre_m)?;
        for s in self.table.size_m {
            in_range("table.size_m", s, 0.01, 10.0)?;
        }
        let f = &self.fixture;
        finite("fixture.nominal_position_m", &f.nominal_position_m)?;
        in_range("fixture.nominal_yaw_deg", f.nominal_yaw_deg, -180.0, 180.0)?;
        for s in f.plate_size_m {
            in_range("fixture.plate_size_m", s, 0.001, 2.0)?;
        }
        finite("fixture.plate_centre_pf_m", &f.plate_centre_pf_m)?;
        in_range("fixture.cue_radius_m", f.cue_radius_m, 0.001, 0.1)?;
        for c in &f.cues_pf_m {
            finite("fixture.cues_pf_m", c)?;
        }
        let n_cues = f.cues_pf_m.len();
        if !(crate::engine::MIN_CUES..=crate::engine::MAX_CUES).contains(&n_cues) {
            return bad(
                "fixture.cues_pf_m",
                format!(
                    "lists {n_cues} cues: a fixture has {} to {}",
                    crate::engine::MIN_CUES,
                    crate::engine::MAX_CUES
                ),
            );
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let key = |k: &str| format!("obstacles[{i}].{k}");
            finite(&key("centre_m"), &o.centre_m)?;
            for s in o.size_m {
                in_range(&key("size_m"), s, 0.001, 10.0)?;
            }
            in_range(&key("yaw_deg"), o.yaw_deg, -180.0, 180.0)?;
            if o.name.trim().is_empty() {
                return bad(&key("name"), "is empty: give the obstacle a name".into());
            }
        }
        self.teach.validate()?;
        // The cues are told apart by their distances (detection labels them so; for three cues
        // that is the scalene triangle the paper's PF construction needs): a near-symmetric
        // design would flip with noise.
        let cues: Vec<Vector3<f64>> = f.cues_pf_m.iter().map(|c| Vector3::from(*c)).collect();
        crate::engine::check_cue_design(&cues, self.teach.min_side_difference_m).map_err(|e| {
            Error::InvalidArgument {
                name: "key `fixture.cues_pf_m`".into(),
                message: format!("the cues cannot be told apart: {e}"),
            }
        })?;
        for (k, t) in self.targets.iter().enumerate() {
            t.validate()?;
            if self.targets[..k].iter().any(|o| o.id == t.id) {
                return bad("targets", format!("target id {:?} appears twice", t.id));
            }
        }
        check_arcs(&self.targets)?;
        Ok(())
    }

    /// The targets to teach: the design's `[[targets]]`, or, when it lists none, the ones
    /// extracted from the part's glue path (`[part] glue_path`) on its mesh (see
    /// [`crate::cad::extract_targets`]).
    pub fn teach_targets(&self) -> Result<Vec<Target>> {
        if !self.targets.is_empty() {
            return Ok(self.targets.clone());
        }
        let (glue, mesh) = self.part_cad()?;
        Ok(crate::cad::extract_targets(&mesh, &glue)?.targets)
    }

    /// The part's glue path, and its mesh read in the glue path's unit (PF, m).
    fn part_cad(&self) -> Result<(crate::cad::GluePath, crate::cad::PartMesh)> {
        let glue = crate::cad::GluePath::load(&self.resolve(&self.part.glue_path))?;
        let mesh = crate::cad::PartMesh::load(&self.resolve(&self.part.mesh), glue.unit)?;
        Ok((glue, mesh))
    }

    /// The part's bounding box in PF (m), from its mesh in the glue path's unit.
    pub fn part_bounds_pf_m(&self) -> Result<[[f64; 3]; 2]> {
        Ok(self.part_cad()?.1.bounds_pf())
    }

    /// What the engine is told of the cell ([`CellSetup`]): the nominal cameras, the cue
    /// design, the floor, the nominal fixture placement, the part's box (the preplan keeps the
    /// tool out of it) and the clear pose. The LED frames are `[[robot.leds]]`'s (the URDF's
    /// `led` by default), the tip frame is the URDF's `tool_tip`.
    pub fn cell_setup(&self) -> Result<CellSetup> {
        let cameras = self
            .cameras
            .iter()
            .map(|c| {
                Ok(CameraSetup {
                    name: c.name.clone(),
                    width: c.width,
                    height: c.height,
                    nominal: c.nominal.pinhole()?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let f = &self.fixture;
        let (_, mesh) = self.part_cad()?;
        Ok(CellSetup {
            cameras,
            cues_pf_m: f.cues_pf_m.iter().map(|c| Vector3::from(*c)).collect(),
            cue_radius_m: f.cue_radius_m,
            cue_normal_pf: Vector3::y(),
            leds: self.robot.tool_leds(),
            tip_frame: "tool_tip".into(),
            floor_z_bf_m: self.table.top_centre_m[2],
            nominal_bf_from_pf: f.nominal_bf_from_pf(),
            part_bounds_pf_m: Some(mesh.bounds_pf()),
            part_triangles_pf_m: mesh.triangles_pf(),
            boxes: self.setup_boxes(),
            clear_joints: self.robot.home_joints_deg.map(f64::to_radians),
        })
    }

    /// The boxes of the engine's collision model: the table (BF), the fixture plate (PF) and
    /// the design's obstacles (BF).
    pub fn setup_boxes(&self) -> Vec<SetupBox> {
        let t = &self.table;
        let f = &self.fixture;
        let half = |s: &[f64; 3]| vec3(s) / 2.0;
        let mut out = vec![
            SetupBox {
                name: "table".into(),
                half_size_m: half(&t.size_m),
                pose: Isometry3::translation(
                    t.top_centre_m[0],
                    t.top_centre_m[1],
                    t.top_centre_m[2] - t.size_m[2] / 2.0,
                ),
                on_fixture: false,
            },
            SetupBox {
                name: "fixture plate".into(),
                half_size_m: half(&f.plate_size_m),
                pose: Isometry3::translation(
                    f.plate_centre_pf_m[0],
                    f.plate_centre_pf_m[1],
                    f.plate_centre_pf_m[2],
                ),
                on_fixture: true,
            },
        ];
        out.extend(self.obstacles.iter().map(|o| SetupBox {
            name: o.name.clone(),
            half_size_m: half(&o.size_m),
            pose: o.bf_from_box(),
            on_fixture: false,
        }));
        out
    }
}

/// A circular move is a target marked `arc_via` followed at once by one marked `arc_end`;
/// either alone would silently become a straight move, so it is an error naming the target.
pub fn check_arcs(targets: &[Target]) -> Result<()> {
    use crate::engine::Motion;
    for (k, t) in targets.iter().enumerate() {
        let next = targets.get(k + 1).map(|n| n.motion);
        let prev = k.checked_sub(1).map(|p| targets[p].motion);
        match t.motion {
            Motion::ArcVia if next != Some(Motion::ArcEnd) => {
                return bad(
                    "targets",
                    format!(
                        "target {:?} is an arc's via point (motion = \"arc_via\") but the next target does not end the arc (motion = \"arc_end\")",
                        t.id
                    ),
                )
            }
            Motion::ArcEnd if prev != Some(Motion::ArcVia) => {
                return bad(
                    "targets",
                    format!(
                        "target {:?} ends an arc (motion = \"arc_end\") but the target before it is not its via point (motion = \"arc_via\")",
                        t.id
                    ),
                )
            }
            _ => {}
        }
    }
    Ok(())
}
