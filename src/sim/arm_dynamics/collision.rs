//! The arm's and tool's collision shapes against the cell, checked after every physics step:
//! the first touch stops the arm with a named collision.
//!
//! The shapes are not in rapier's collider set: as sensors they exert no force, and rapier's
//! broad and narrow phases (bounding boxes and a BVH refreshed for every moving collider at
//! every step) were a quarter of the arm's simulation time. Instead each arm-shape/obstacle
//! pair keeps its last measured clearance (parry's exact distance) and a bound on how far any
//! point of the arm shape has moved since (its bounding sphere's centre travel plus radius ×
//! rotation angle, summed over steps); while the bound stays below the clearance less
//! [`CLEARANCE_MARGIN_M`] the pair cannot touch and is not tested. A pair that may touch is
//! tested exactly (parry's intersection test, rapier's sensor test) at that step. The result is
//! the same as testing every pair at every step ([`ContactChecks::EveryStep`], which
//! `tests/arm_dynamics.rs` compares against), at a fraction of the cost: most pairs are
//! centimetres apart and are tested once in many steps.

use nalgebra::Isometry3;
use rapier3d::parry::query;
use rapier3d::prelude::*;

use super::ArmDynamics;
use crate::error::{Error, Result};
use crate::robot::shape_distance;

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

/// How a pair's clearance (m) is shortened for rounding: f32 poses and parry's distance are
/// exact to well under a micrometre at the cell's scale; 0.1 mm is far beyond that.
pub const CLEARANCE_MARGIN_M: f64 = 1e-4;

/// How often the arm's shapes are tested against the cell's obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactChecks {
    /// A pair is tested at a step only when its last clearance, less the distance its arm
    /// shape may have moved since, leaves less than [`CLEARANCE_MARGIN_M`]: the default.
    #[default]
    WhereTheyMayTouch,
    /// Every pair at every step: the reference the default is checked against.
    EveryStep,
}

/// One of the arm's collision shapes, riding on a link's body.
pub(super) struct ArmShape {
    /// The URDF link it belongs to.
    pub link: String,
    /// The link's body in rapier's set.
    pub body: RigidBodyHandle,
    /// The shape's pose on the body (body frame, m).
    pub body_from_shape: Isometry<Real>,
    pub shape: SharedShape,
    /// Its bounding sphere's centre (shape frame, m) and radius (m).
    centre: Point<Real>,
    radius_m: f64,
    /// Its pose (BF) at the last update.
    bf_from_shape: Isometry<Real>,
    /// How far any of its points may have moved since the watch began (m): the sum of the
    /// per-step bounds.
    travel_m: f64,
}

impl ArmShape {
    pub(super) fn new(
        link: String,
        body: RigidBodyHandle,
        body_from_shape: Isometry<Real>,
        shape: SharedShape,
    ) -> Self {
        let sphere = shape.compute_local_bounding_sphere();
        ArmShape {
            link,
            body,
            body_from_shape,
            shape,
            centre: sphere.center,
            radius_m: sphere.radius as f64,
            bf_from_shape: Isometry::identity(),
            travel_m: 0.0,
        }
    }
}

/// An obstacle in the form the checks use: f32 pose (BF), as rapier held it.
struct CellObstacle {
    name: String,
    shape: SharedShape,
    bf_from_obstacle: Isometry<Real>,
}

/// What is known of one arm-shape/obstacle pair since its last exact test.
#[derive(Debug, Clone, Copy)]
struct PairState {
    /// The distance between them at the last test (m); 0 when touching or untested.
    clearance_m: f64,
    /// The arm shape's travel at that test (m).
    travel_at_test_m: f64,
    touching: bool,
}

const UNTESTED: PairState = PairState {
    clearance_m: 0.0,
    travel_at_test_m: 0.0,
    touching: false,
};

/// The arm's shapes, the cell's obstacles and what is known of every pair.
pub(super) struct CollisionWatch {
    pub arm: Vec<ArmShape>,
    obstacles: Vec<CellObstacle>,
    /// Row-major: arm shape × obstacle.
    pairs: Vec<PairState>,
    pub checks: ContactChecks,
}

impl CollisionWatch {
    pub(super) fn new(arm: Vec<ArmShape>) -> Self {
        CollisionWatch {
            arm,
            obstacles: Vec::new(),
            pairs: Vec::new(),
            checks: ContactChecks::default(),
        }
    }

    /// Forgets every clearance: the next update tests every pair (after a jump of the arm
    /// or a change of the obstacles).
    pub(super) fn forget(&mut self) {
        self.pairs = vec![UNTESTED; self.arm.len() * self.obstacles.len()];
    }

    /// Takes the arm shapes' poses from `bodies` and tests every pair that may touch now.
    pub(super) fn update(&mut self, bodies: &RigidBodySet) {
        let n_obstacles = self.obstacles.len();
        for (i, a) in self.arm.iter_mut().enumerate() {
            // The pose as rapier would place a collider on this body.
            let now = *bodies[a.body].position() * a.body_from_shape;
            let before = a.bf_from_shape;
            let centre_moved = ((now * a.centre) - (before * a.centre)).norm() as f64;
            // |imaginary part| = sin(θ/2): robust for the small angles of one step.
            let turn = (now.rotation * before.rotation.inverse())
                .into_inner()
                .imag();
            let angle = 2.0 * (turn.norm() as f64).min(1.0).asin();
            a.travel_m += centre_moved + a.radius_m * angle;
            a.bf_from_shape = now;
            for (j, o) in self.obstacles.iter().enumerate() {
                let pair = &mut self.pairs[i * n_obstacles + j];
                let may_touch = self.checks == ContactChecks::EveryStep
                    || a.travel_m - pair.travel_at_test_m + CLEARANCE_MARGIN_M >= pair.clearance_m;
                if !may_touch {
                    continue;
                }
                *pair = test_pair(a, o);
            }
        }
    }

    /// The (arm shape, obstacle) index pairs touching at the last update.
    pub(super) fn touching(&self) -> Vec<(usize, usize)> {
        let n = self.obstacles.len();
        (0..self.pairs.len())
            .filter(|k| self.pairs[*k].touching)
            .map(|k| (k / n, k % n))
            .collect()
    }
}

/// Tests one pair exactly: touching (rapier's sensor test) and, if not, the clearance. A
/// pair parry cannot test is taken as touching: nothing moves through an obstacle unchecked.
fn test_pair(a: &ArmShape, o: &CellObstacle) -> PairState {
    let touching =
        query::intersection_test(&a.bf_from_shape, &*a.shape, &o.bf_from_obstacle, &*o.shape)
            .unwrap_or(true);
    let clearance_m = if touching {
        0.0
    } else {
        shape_distance(&a.bf_from_shape, &*a.shape, &o.bf_from_obstacle, &*o.shape)
    };
    PairState {
        clearance_m,
        travel_at_test_m: a.travel_m,
        touching,
    }
}

impl ArmDynamics {
    /// Replaces the cell's obstacles (e.g. after the fixture moved).
    pub fn set_obstacles(&mut self, obstacles: &[Obstacle]) {
        self.watch.obstacles = obstacles
            .iter()
            .map(|o| CellObstacle {
                name: o.name.clone(),
                shape: o.shape.clone(),
                bf_from_obstacle: o.bf_from_obstacle.cast::<f32>(),
            })
            .collect();
        self.watch.forget();
        self.watch.update(&self.bodies);
    }

    /// Chooses how often the arm's shapes are tested against the obstacles (the default
    /// tests a pair only where it may touch; [`ContactChecks::EveryStep`] is the reference).
    pub fn set_contact_checks(&mut self, checks: ContactChecks) {
        self.watch.checks = checks;
    }

    /// The arm–obstacle pairs touching now.
    pub(super) fn touching(&self) -> Vec<(usize, usize)> {
        self.watch.touching()
    }

    /// The first arm shape touching an obstacle, as an error naming both; pairs in
    /// `excused` (touching when the move began, being backed out of) are passed over.
    pub(super) fn check_contacts_except(&self, excused: &[(usize, usize)]) -> Result<()> {
        for (a, b) in self.watch.touching() {
            if excused.contains(&(a, b)) {
                continue;
            }
            let shape = &self.watch.arm[a];
            let p = self.bodies[shape.body].translation().cast::<f64>();
            return Err(Error::Collision {
                link: shape.link.clone(),
                obstacle: self.watch.obstacles[b].name.clone(),
                joints_deg: self.q.map(f64::to_degrees),
                near_bf_m: [p.x, p.y, p.z],
            });
        }
        Ok(())
    }
}
