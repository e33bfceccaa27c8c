//! A serial kinematic chain loaded from a URDF (via `urdf-rs`), with named fixed frames.
//!
//! The actuated joints (revolute, continuous, prismatic) must form one chain from the root
//! link; fixed joints may branch anywhere (an end-effector carries several frames: `tool0`,
//! `led`, `tool_tip`). Every link becomes a named frame. Forward kinematics is the product
//! `T = O_1 M_1(q_1) O_2 M_2(q_2) … G_frame`, with `O_i` the joint's origin (including any fixed
//! joints before it), `M_i` the motion about/along its axis, and `G_frame` the fixed transform
//! from the last actuated link to the frame. Lengths in metres, angles in radians, in BF (the
//! URDF's root link).
//!
//! `package://NAME/…` mesh paths are resolved without ROS: the folder `NAME` is searched among
//! the URDF file's ancestors (and their children), so a robot description can be used where it
//! lies in this repository.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::{read_text, Error, Result};

/// How an actuated joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum JointKind {
    /// Rotation about the axis (rad).
    Revolute,
    /// Translation along the axis (m).
    Prismatic,
}

/// One actuated joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// URDF joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Transform from the previous actuated link's frame to this joint's frame at q = 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint's frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit (rad or m; −∞ for a continuous joint).
    pub lower: f64,
    /// Upper position limit (rad or m; +∞ for a continuous joint).
    pub upper: f64,
    /// Speed limit (rad/s or m/s; +∞ when the URDF gives none).
    pub max_speed: f64,
}

/// Geometry of a link's visual or collision element.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A box with full side lengths (m).
    Box {
        /// Side lengths along x, y, z (m).
        size: Vector3<f64>,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A capsule along its local z axis.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// A mesh file, its path resolved (see the module docs).
    Mesh {
        /// Resolved path to the mesh file.
        path: PathBuf,
        /// Scale per axis.
        scale: Vector3<f64>,
    },
}

/// A visual or collision element, placed in its link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkShape {
    /// Pose of the shape in the link frame.
    pub link_from_shape: Isometry3<f64>,
    /// The geometry.
    pub shape: Shape,
    /// RGBA colour (0..1), if the URDF gives one.
    pub rgba: Option<[f64; 4]>,
}

/// A link: its place on the chain and its geometry and mass.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainLink {
    /// URDF link name (also the frame's name).
    pub name: String,
    /// Number of actuated joints between the root and this link (0 = fixed to the root).
    pub after_joints: usize,
    /// Transform from the frame of the last actuated link before it to this link.
    pub fixed_from: Isometry3<f64>,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub centre_of_mass: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the link frame's axes (kg·m²).
    pub inertia: Matrix3<f64>,
    /// Visual geometry.
    pub visuals: Vec<LinkShape>,
    /// Collision geometry.
    pub collisions: Vec<LinkShape>,
}

/// A serial chain with named frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// Robot name from the URDF.
    pub name: String,
    /// Actuated joints from the root outwards.
    pub joints: Vec<ChainJoint>,
    /// All links (frames), root first.
    pub links: Vec<ChainLink>,
    frame_index: HashMap<String, usize>,
}

fn isometry(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl SerialChain {
    /// Loads a URDF file; mesh paths are resolved relative to it.
    pub fn from_urdf_file(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Self::from_urdf_str(&text, path)
    }

    /// Parses URDF text; `path` names it in errors and anchors relative mesh paths.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self> {
        let err = |message: String| Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            message,
        };
        let robot =
            urdf_rs::read_from_string(text).map_err(|e| err(format!("not a valid URDF: {e}")))?;
        if robot.links.is_empty() {
            return Err(err("the URDF has no links".into()));
        }
        let mut link_names: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_names.insert(l.name.as_str(), i).is_some() {
                return Err(err(format!("link `{}` is defined twice", l.name)));
            }
        }
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        for (j, joint) in robot.joints.iter().enumerate() {
            let o = &joint.origin;
            if !o.xyz.0.iter().chain(&o.rpy.0).all(|v| v.is_finite()) {
                return Err(err(format!(
                    "joint `{}` has a non-finite origin (xyz {:?}, rpy {:?})",
                    joint.name, o.xyz.0, o.rpy.0
                )));
            }
            if robot.joints[..j].iter().any(|p| p.name == joint.name) {
                return Err(err(format!("joint `{}` is defined twice", joint.name)));
            }
            for end in [&joint.parent.link, &joint.child.link] {
                if !link_names.contains_key(end.as_str()) {
                    return Err(err(format!(
                        "joint `{}` refers to a missing link `{end}`",
                        joint.name
                    )));
                }
            }
            if let Some(prev) = parent_joint.insert(&joint.child.link, j) {
                return Err(err(format!(
                    "link `{}` has two parent joints (`{}` and `{}`)",
                    joint.child.link, robot.joints[prev].name, joint.name
                )));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_joint.contains_key(n))
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return Err(err("the links form a loop (no root link)".into())),
            many => return Err(err(format!("more than one root link: {}", many.join(", ")))),
        };
        let base_dir = path.parent().unwrap_or(Path::new("."));

        // Walk from the root: for every link, the actuated joints on its path and the fixed
        // transform accumulated since the last of them.
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        for (j, joint) in robot.joints.iter().enumerate() {
            children
                .entry(joint.parent.link.as_str())
                .or_default()
                .push(j);
        }
        struct Visit<'a> {
            link: &'a str,
            actuated: Vec<usize>,
            fixed: Isometry3<f64>,
        }
        let mut order: Vec<Visit> = Vec::new();
        let mut stack = vec![Visit {
            link: root,
            actuated: Vec::new(),
            fixed: Isometry3::identity(),
        }];
        while let Some(v) = stack.pop() {
            for &j in children.get(v.link).map(|c| c.as_slice()).unwrap_or(&[]) {
                let joint = &robot.joints[j];
                let origin = v.fixed * isometry(&joint.origin);
                let (actuated, fixed) = match &joint.joint_type {
                    urdf_rs::JointType::Fixed => (v.actuated.clone(), origin),
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous | urdf_rs::JointType::Prismatic => {
                        let mut a = v.actuated.clone();
                        a.push(j);
                        (a, Isometry3::identity())
                    }
                    other => {
                        return Err(err(format!(
                            "joint `{}` is of unsupported type {other:?} (revolute, continuous, prismatic and fixed are supported)",
                            joint.name
                        )))
                    }
                };
                stack.push(Visit {
                    link: &joint.child.link,
                    actuated,
                    fixed,
                });
            }
            order.push(v);
        }
        // Every link hangs from the root: links left over form a loop among themselves.
        if order.len() < robot.links.len() {
            let seen: std::collections::HashSet<&str> = order.iter().map(|v| v.link).collect();
            let loose: Vec<&str> = robot
                .links
                .iter()
                .map(|l| l.name.as_str())
                .filter(|n| !seen.contains(n))
                .collect();
            return Err(err(format!(
                "links {} are not connected to the root link `{root}` (their joints form a loop)",
                loose.join(", ")
            )));
        }
        // The chain is the longest actuated path; every actuated joint must lie on it.
        let chain_ids: Vec<usize> = order
            .iter()
            .map(|v| &v.actuated)
            .max_by_key(|a| a.len())
            .cloned()
            .unwrap_or_default();
        for v in &order {
            if !v.actuated.iter().zip(&chain_ids).all(|(a, b)| a == b)
                || v.actuated.len() > chain_ids.len()
            {
                let off = v
                    .actuated
                    .iter()
                    .find(|j| !chain_ids.contains(j))
                    .copied()
                    .unwrap_or(0);
                return Err(err(format!(
                    "not a serial chain: joint `{}` branches off the chain through `{}`",
                    robot.joints[off].name,
                    chain_ids
                        .last()
                        .map(|&j| robot.joints[j].name.as_str())
                        .unwrap_or("?")
                )));
            }
        }
        // Origins of actuated joints include the fixed transforms before them.
        let mut joints = Vec::new();
        for (k, &j) in chain_ids.iter().enumerate() {
            let joint = &robot.joints[j];
            let parent_visit = order
                .iter()
                .find(|v| v.link == joint.parent.link)
                .expect("visited");
            debug_assert_eq!(parent_visit.actuated.len(), k);
            let origin = parent_visit.fixed * isometry(&joint.origin);
            let [ax, ay, az] = joint.axis.xyz.0;
            let axis_v = Vector3::new(ax, ay, az);
            if axis_v.norm() <= 1e-9 || !axis_v.norm().is_finite() {
                return Err(err(format!("joint `{}` has a zero axis", joint.name)));
            }
            let (kind, lower, upper) = match joint.joint_type {
                urdf_rs::JointType::Continuous => {
                    (JointKind::Revolute, f64::NEG_INFINITY, f64::INFINITY)
                }
                urdf_rs::JointType::Prismatic => {
                    (JointKind::Prismatic, joint.limit.lower, joint.limit.upper)
                }
                _ => (JointKind::Revolute, joint.limit.lower, joint.limit.upper),
            };
            if lower.is_nan() || upper.is_nan() || lower > upper {
                return Err(err(format!(
                    "joint `{}` has invalid limits [{lower}, {upper}]",
                    joint.name
                )));
            }
            if lower == upper {
                return Err(err(format!(
                    "joint `{}` cannot move: lower = upper = {lower} (no <limit lower=… upper=…>?)",
                    joint.name
                )));
            }
            let v = joint.limit.velocity;
            joints.push(ChainJoint {
                name: joint.name.clone(),
                kind,
                origin,
                axis: Unit::new_normalize(axis_v),
                lower,
                upper,
                max_speed: if v > 0.0 && v.is_finite() {
                    v
                } else {
                    f64::INFINITY
                },
            });
        }
        let mut links = Vec::new();
        let mut frame_index = HashMap::new();
        for v in &order {
            let l = &robot.links[link_names[v.link]];
            let shapes = |elements: Vec<(&urdf_rs::Pose, &urdf_rs::Geometry, Option<[f64; 4]>)>| -> Result<Vec<LinkShape>> {
                elements
                    .into_iter()
                    .map(|(origin, g, rgba)| {
                        Ok(LinkShape {
                            link_from_shape: isometry(origin),
                            shape: shape(g, base_dir).map_err(|m| err(format!("link `{}`: {m}", l.name)))?,
                            rgba,
                        })
                    })
                    .collect()
            };
            let colour = |m: &Option<urdf_rs::Material>| -> Option<[f64; 4]> {
                let m = m.as_ref()?;
                m.color.as_ref().map(|c| c.rgba.0).or_else(|| {
                    robot
                        .materials
                        .iter()
                        .find(|x| x.name == m.name)
                        .and_then(|x| x.color.as_ref())
                        .map(|c| c.rgba.0)
                })
            };
            let visuals = shapes(
                l.visual
                    .iter()
                    .map(|x| (&x.origin, &x.geometry, colour(&x.material)))
                    .collect(),
            )?;
            let collisions = shapes(
                l.collision
                    .iter()
                    .map(|x| (&x.origin, &x.geometry, None))
                    .collect(),
            )?;
            check_link_numbers(l).map_err(|m| err(format!("link `{}`: {m}", l.name)))?;
            frame_index.insert(l.name.clone(), links.len());
            let [cx, cy, cz] = l.inertial.origin.xyz.0;
            let i = &l.inertial.inertia;
            let inertia_local = Matrix3::new(
                i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
            );
            let [r, p, y] = l.inertial.origin.rpy.0;
            let rot = *UnitQuaternion::from_euler_angles(r, p, y)
                .to_rotation_matrix()
                .matrix();
            links.push(ChainLink {
                name: l.name.clone(),
                after_joints: v.actuated.len(),
                fixed_from: v.fixed,
                mass: l.inertial.mass.value,
                centre_of_mass: Vector3::new(cx, cy, cz),
                inertia: rot * inertia_local * rot.transpose(),
                visuals,
                collisions,
            });
        }
        Ok(SerialChain {
            name: robot.name,
            joints,
            links,
            frame_index,
        })
    }

    /// Number of actuated joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The link (frame) called `name`, or an error listing the frames.
    pub fn frame(&self, name: &str) -> Result<&ChainLink> {
        self.frame_index
            .get(name)
            .map(|&i| &self.links[i])
            .ok_or_else(|| {
                let mut names: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).collect();
                names.sort_unstable();
                Error::InvalidArgument {
                    name: "frame".into(),
                    message: format!(
                        "no frame `{name}` in robot `{}` (frames: {})",
                        self.name,
                        names.join(", ")
                    ),
                }
            })
    }

    /// Transforms of every actuated link, `bf_from_link_i` for i = 0..=dof (0 = the root).
    pub fn joint_frames(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut out = Vec::with_capacity(self.joints.len() + 1);
        let mut t = Isometry3::identity();
        out.push(t);
        for (j, &qi) in self.joints.iter().zip(q) {
            t *= j.origin * motion(j, qi);
            out.push(t);
        }
        out
    }

    /// Forward kinematics: `bf_from_frame` for joint positions `q` (rad or m, one per joint).
    pub fn forward(&self, q: &[f64], frame: &str) -> Result<Isometry3<f64>> {
        if q.len() != self.joints.len() {
            return Err(Error::InvalidArgument {
                name: "joints".into(),
                message: format!(
                    "robot `{}` has {} joints, got {} values",
                    self.name,
                    self.joints.len(),
                    q.len()
                ),
            });
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("joint {}", i + 1),
                value: q[i],
            });
        }
        let link = self.frame(frame)?;
        let mut t = Isometry3::identity();
        for (j, &qi) in self.joints.iter().zip(q).take(link.after_joints) {
            t *= j.origin * motion(j, qi);
        }
        Ok(t * link.fixed_from)
    }
}

/// The joint's motion at position `q`.
#[inline]
pub(crate) fn motion(j: &ChainJoint, q: f64) -> Isometry3<f64> {
    match j.kind {
        JointKind::Revolute => Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&j.axis, q),
        ),
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(j.axis.into_inner() * q),
            UnitQuaternion::identity(),
        ),
    }
}

/// Checks a link's numbers: its inertial (a NaN there reached the twin's dynamics and came
/// out as "joint 6 did not settle: NaN µrad"), and its shapes' origins and sizes.
fn check_link_numbers(l: &urdf_rs::Link) -> std::result::Result<(), String> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let pose_ok = |p: &urdf_rs::Pose| finite(&p.xyz.0) && finite(&p.rpy.0);
    let i = &l.inertial;
    if !pose_ok(&i.origin) {
        return Err(format!(
            "the inertial origin is not finite (xyz {:?}, rpy {:?})",
            i.origin.xyz.0, i.origin.rpy.0
        ));
    }
    if !(i.mass.value.is_finite() && i.mass.value >= 0.0) {
        return Err(format!("mass {} kg must be a number ≥ 0", i.mass.value));
    }
    let t = &i.inertia;
    if !finite(&[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz])
        || t.ixx < 0.0
        || t.iyy < 0.0
        || t.izz < 0.0
    {
        return Err(format!(
            "inertia (ixx {}, iyy {}, izz {}, ixy {}, ixz {}, iyz {}) kg·m² must be finite with \
             a non-negative diagonal",
            t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz
        ));
    }
    let shapes = l
        .visual
        .iter()
        .map(|v| ("visual", &v.origin, &v.geometry))
        .chain(
            l.collision
                .iter()
                .map(|c| ("collision", &c.origin, &c.geometry)),
        );
    for (what, origin, g) in shapes {
        if !pose_ok(origin) {
            return Err(format!("a {what} origin is not finite"));
        }
        let sizes: Vec<f64> = match g {
            urdf_rs::Geometry::Box { size } => size.0.to_vec(),
            urdf_rs::Geometry::Cylinder { radius, length }
            | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
            urdf_rs::Geometry::Sphere { radius } => vec![*radius],
            urdf_rs::Geometry::Mesh { scale, .. } => {
                scale.map(|s| s.0.to_vec()).unwrap_or_default()
            }
        };
        if !sizes.iter().all(|x| x.is_finite() && *x > 0.0) {
            return Err(format!(
                "a {what} shape's size or scale {sizes:?} must be positive numbers"
            ));
        }
    }
    Ok(())
}

fn shape(g: &urdf_rs::Geometry, base_dir: &Path) -> std::result::Result<Shape, String> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            size: Vector3::from(size.0),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => Shape::Mesh {
            path: resolve_package_path(filename, base_dir)?,
            scale: scale
                .as_ref()
                .map(|s| Vector3::from(s.0))
                .unwrap_or(Vector3::new(1.0, 1.0, 1.0)),
        },
    })
}

/// Resolves a URDF resource path without ROS: `package://NAME/rest` is looked up as a folder
/// `NAME` that is `base_dir` or one of its ancestors, or a child of one of them; `file://` and
/// plain paths are taken relative to `base_dir`. The file itself need not exist yet.
pub fn resolve_package_path(
    filename: &str,
    base_dir: &Path,
) -> std::result::Result<PathBuf, String> {
    if let Some(rest) = filename.strip_prefix("package://") {
        let (package, inner) = rest.split_once('/').unwrap_or((rest, ""));
        for dir in base_dir.ancestors() {
            if dir.file_name().is_some_and(|n| n == package) {
                return Ok(dir.join(inner));
            }
            let child = dir.join(package);
            if child.is_dir() {
                return Ok(child.join(inner));
            }
        }
        return Err(format!(
            "cannot resolve `{filename}`: no folder `{package}` at or above {}",
            base_dir.display()
        ));
    }
    let plain = filename.strip_prefix("file://").unwrap_or(filename);
    Ok(base_dir.join(plain))
}
