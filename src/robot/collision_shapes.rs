//! The arm's collision shapes: the URDF's `<collision>` geometry of every moving link, as
//! parry shapes (f32, as rapier holds them) on the actuated link each rides on. The twin's
//! contact watch and the engine's clearance checks use the same shapes.

use nalgebra::{Isometry3, Vector3};
use rapier3d::parry::math::{Isometry, Real};
use rapier3d::parry::query;
use rapier3d::parry::shape::{Shape as ParryShape, SharedShape};

use super::chain::{SerialChain, Shape};

/// How far short of the tool tip (m) the tool's collision shape ends: the felt tip, which
/// may touch the part.
pub const FELT_TIP_M: f64 = 0.003;

/// One collision shape of a moving link.
#[derive(Clone)]
pub struct ArmCollisionShape {
    /// The URDF link it belongs to.
    pub link: String,
    /// The actuated joints between the root and it (1..=dof): it rides on that joint's frame.
    pub after_joints: usize,
    /// Its pose in that joint's frame (`chain.joint_frames(q)[after_joints]`, m).
    pub joint_from_shape: Isometry3<f64>,
    /// The shape (m).
    pub shape: SharedShape,
}

impl std::fmt::Debug for ArmCollisionShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmCollisionShape")
            .field("link", &self.link)
            .field("after_joints", &self.after_joints)
            .finish()
    }
}

/// A URDF shape as parry's (None for meshes: the IRB 140 URDF here collides with
/// primitives). Parry's cylinders and capsules stand on y; place them with
/// [`shape_from_urdf`].
pub fn parry_shape(shape: &Shape) -> Option<SharedShape> {
    match shape {
        Shape::Box { size } => Some(SharedShape::cuboid(
            (size[0] / 2.0) as f32,
            (size[1] / 2.0) as f32,
            (size[2] / 2.0) as f32,
        )),
        Shape::Cylinder { radius, length } => Some(SharedShape::cylinder(
            (*length / 2.0) as f32,
            *radius as f32,
        )),
        Shape::Sphere { radius } => Some(SharedShape::ball(*radius as f32)),
        Shape::Capsule { radius, length } => Some(SharedShape::capsule_y(
            (*length / 2.0) as f32,
            *radius as f32,
        )),
        Shape::Mesh { .. } => None,
    }
}

/// The distance between two shapes (m; 0 when they touch or overlap; 0 too for a pair parry
/// cannot measure, so that nothing passes unchecked).
///
/// Two cuboids are measured by the general convex (GJK) query: parry 0.25's own
/// cuboid–cuboid distance (SAT) can overestimate the gap (dimforge/parry#431; measured here:
/// 30.0 mm for two boxes 0.4 mm apart, with parallel faces).
pub fn shape_distance(
    pos1: &Isometry<Real>,
    shape1: &dyn ParryShape,
    pos2: &Isometry<Real>,
    shape2: &dyn ParryShape,
) -> f64 {
    if let (Some(c1), Some(c2)) = (shape1.as_cuboid(), shape2.as_cuboid()) {
        let pos12 = pos1.inv_mul(pos2);
        return query::details::distance_support_map_support_map(&pos12, c1, c2) as f64;
    }
    query::distance(pos1, shape1, pos2, shape2).map_or(0.0, |d| d as f64)
}

/// Parry's y-axis shapes turned to stand on the URDF's z axis.
pub fn z_from_y() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2)
}

/// The turn from a URDF shape's frame to its parry shape's: [`z_from_y`] for the shapes that
/// stand on an axis (cylinders, capsules), none for boxes and spheres.
pub fn shape_from_urdf(shape: &Shape) -> Isometry3<f64> {
    match shape {
        Shape::Cylinder { .. } | Shape::Capsule { .. } => z_from_y(),
        _ => Isometry3::identity(),
    }
}

/// The collision shapes of every link that moves (links fixed to the root are left out), in
/// the URDF's order. The `tool` link's cylinders end [`FELT_TIP_M`] short of the tool tip,
/// `tip_from_tool0_m` (m) from tool0 along the tool axis.
pub fn arm_collision_shapes(chain: &SerialChain, tip_from_tool0_m: f64) -> Vec<ArmCollisionShape> {
    let felt_cut = tip_from_tool0_m - FELT_TIP_M;
    let mut out = Vec::new();
    for l in chain.links.iter().filter(|l| l.after_joints > 0) {
        for c in &l.collisions {
            let Some(mut shape) = parry_shape(&c.shape) else {
                continue;
            };
            let mut link_from_shape = c.link_from_shape;
            if l.name == "tool" {
                if let Shape::Cylinder { radius, length } = c.shape {
                    let top = c.link_from_shape.translation.vector.z + length / 2.0;
                    if top > felt_cut {
                        let bottom = top - length;
                        let new_len = (felt_cut - bottom).max(1e-3);
                        link_from_shape.translation.vector.z = bottom + new_len / 2.0;
                        shape = SharedShape::cylinder((new_len / 2.0) as f32, radius as f32);
                    }
                }
            }
            out.push(ArmCollisionShape {
                link: l.name.clone(),
                after_joints: l.after_joints,
                joint_from_shape: l.fixed_from * link_from_shape * shape_from_urdf(&c.shape),
                shape,
            });
        }
    }
    out
}
