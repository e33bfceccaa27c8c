//! The arm's and tool's collision shapes against the cell: sensor colliders checked at every
//! step, the first touch stops the arm with a named collision.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;

use super::ArmDynamics;
use crate::error::{Error, Result};
use crate::robot::Shape;

/// Something the arm may run into: a fixed obstacle of the cell.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Its name, for errors ("table", "fixture plate", "part").
    pub name: String,
    /// Its shape.
    pub shape: SharedShape,
    /// Where it is (BF, m).
    pub bf_from_obstacle: Isometry3<f64>,
}

/// Collision groups: the arm's colliders meet the cell's obstacles, not each other.
pub(super) const ARM_GROUP: Group = Group::GROUP_1;
pub(super) const OBSTACLE_GROUP: Group = Group::GROUP_2;

/// How far short of the tool tip (m) the tool's collider ends: the felt tip that touches.
pub const FELT_TIP_M: f64 = 0.003;

pub(super) fn shape_of(shape: &Shape) -> Option<SharedShape> {
    match shape {
        Shape::Box { size } => Some(SharedShape::cuboid(
            (size[0] / 2.0) as f32,
            (size[1] / 2.0) as f32,
            (size[2] / 2.0) as f32,
        )),
        // Parry's cylinders and capsules stand on y; URDF's on z.
        Shape::Cylinder { radius, length } => Some(SharedShape::cylinder(
            (*length / 2.0) as f32,
            *radius as f32,
        )),
        Shape::Sphere { radius } => Some(SharedShape::ball(*radius as f32)),
        Shape::Capsule { radius, length } => Some(SharedShape::capsule_y(
            (*length / 2.0) as f32,
            *radius as f32,
        )),
        // Meshes are drawn, not collided (the IRB 140 URDF here uses primitives).
        Shape::Mesh { .. } => None,
    }
}

/// Parry's y-axis shapes turned to stand on the URDF's z axis.
pub(super) fn z_from_y() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2)
}

impl ArmDynamics {
    /// Replaces the cell's obstacles (e.g. after the fixture moved).
    pub fn set_obstacles(&mut self, obstacles: &[Obstacle]) {
        for (h, _) in self.obstacles.drain(..) {
            self.colliders
                .remove(h, &mut self.islands, &mut self.bodies, false);
        }
        for o in obstacles {
            let c = ColliderBuilder::new(o.shape.clone())
                .position(o.bf_from_obstacle.cast::<f32>())
                .sensor(true)
                .collision_groups(InteractionGroups::new(
                    OBSTACLE_GROUP,
                    ARM_GROUP,
                    InteractionTestMode::And,
                ))
                .build();
            let h = self.colliders.insert(c);
            self.obstacles.push((h, o.name.clone()));
        }
    }

    /// The arm–obstacle pairs touching now.
    pub(super) fn touching(&self) -> Vec<(ColliderHandle, ColliderHandle)> {
        let mut out = Vec::new();
        for (a, _) in &self.arm_colliders {
            for (b, _) in &self.obstacles {
                if self.narrow.intersection_pair(*a, *b) == Some(true) {
                    out.push((*a, *b));
                }
            }
        }
        out
    }

    /// The first arm collider touching an obstacle, as an error naming both; pairs in
    /// `excused` (touching when the move began, being backed out of) are passed over.
    pub(super) fn check_contacts_except(
        &self,
        excused: &[(ColliderHandle, ColliderHandle)],
    ) -> Result<()> {
        for (a, link) in &self.arm_colliders {
            for (b, name) in &self.obstacles {
                if excused.contains(&(*a, *b)) {
                    continue;
                }
                if self.narrow.intersection_pair(*a, *b) == Some(true) {
                    let p = self.bodies[self.colliders[*a].parent().expect("parent")]
                        .translation()
                        .cast::<f64>();
                    return Err(Error::Collision {
                        link: link.clone(),
                        obstacle: name.clone(),
                        joints_deg: self.q.map(f64::to_degrees),
                        near_bf_m: [p.x, p.y, p.z],
                    });
                }
            }
        }
        Ok(())
    }
}
