//! The engine's collision model of the cell, and the check of a commanded move's swept path
//! against it.
//!
//! The model holds only what the engine may know, nominal values:
//! - the arm's collision shapes on the controller's kinematic model (the URDF's
//!   `<collision>` geometry; the tool's shapes end [`crate::robot::FELT_TIP_M`] short of
//!   the tip);
//! - the table and the design's `[[obstacles]]` in BF;
//! - the fixture plate and the part's CAD mesh in PF, placed by the engine's fixture
//!   estimate.
//!
//! Before the fixture is detected its place is known to a few centimetres only. The plate
//! then grows by [`ROUGH_FIXTURE_GROWTH_M`] in its plane, and the part becomes its bounding
//! box grown as much.
//!
//! Every pair of arm shape and obstacle keeps [`MOVE_CLEARANCE_M`], except the tool's shapes
//! against the part and the plate. Those keep [`PROCESS_CLEARANCE_M`], because the tool works
//! 3 mm above the part. The arm's links are not checked against each other: the joint
//! limits and the controller keep those apart.
//!
//! A move is checked along its swept path, as a sequence of joint-linear segments. A joint
//! move is one segment (the controller's MoveAbsJ, and the twin's synchronised joint moves,
//! interpolate the joints linearly). A linear or circular move is the joint samples of its
//! plan, 2 mm apart. Over a fraction of a segment no point of the arm moves farther than the
//! lesser of two bounds: `R = Σ_j |Δq_j| · reach_j` times the fraction, where `reach_j`
//! bounds the distance from joint j's axis to any shape beyond it; and the largest shape
//! centre's chord between the fraction's ends plus its radius times the turn `Σ_j |Δq_j|`
//! plus the path's bulge off the chord. From a configuration whose least slack (clearance
//! less the pair's required clearance) is s, the arm may therefore move
//! `s + SWEEP_TOLERANCE_M` before it must be looked at again (conservative advancement);
//! the next look is as far along as that allows, the step halved until its bound fits. The
//! end keeps the required clearance, the configurations looked at between start and end are
//! allowed half the tolerance, and between those no pair comes closer than the required
//! clearance less [`SWEEP_TOLERANCE_M`]. A move may start too close (where a rougher model
//! of the fixture put it): the pairs too close there may back out, coming no closer than
//! they started.
//!
//! A look finds the least slack exactly but measures few pairs: each pair is bounded below
//! first, by its shape's bounding sphere against the obstacle's box and by its last measured
//! distance along the same sweep less how far the arm has moved since, and pairs are measured
//! in the order of their bounds until no bound can beat the least found. Over the part the
//! pairs farther than the closest one are then measured only once the arm has moved enough
//! to bring them near it (`tests/clearance.rs` compares the check with a look every 0.1 mm).

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::parry::bounding_volume::Aabb;
use rapier3d::parry::math::{Isometry, Real};
use rapier3d::parry::shape::{SharedShape, TriMesh};

use super::cell::CellSetup;
use crate::error::{Error, Result};
use crate::robot::{arm_collision_shapes, shape_distance, ArmCollisionShape, Joints, OpwArm};

/// The clearance every arm shape keeps from every obstacle of the cell (m), except where
/// [`PROCESS_CLEARANCE_M`] applies.
pub const MOVE_CLEARANCE_M: f64 = 0.010;

/// The clearance the tool's shapes keep from the part and the fixture plate (m). The taught
/// tip is 3 mm above the part, and the tool's shapes end 3 mm short of the tip.
pub const PROCESS_CLEARANCE_M: f64 = 0.0005;

/// Between two configurations that the check looked at, a pair may come this much closer
/// than its required clearance (m).
pub const SWEEP_TOLERANCE_M: f64 = 0.0002;

/// How much the fixture's obstacles grow before the fixture is detected (m): the nominal
/// placement and the preplan's rough centroid are good to a few centimetres.
pub const ROUGH_FIXTURE_GROWTH_M: f64 = 0.03;

/// The URDF link whose shapes do the process (the tool); they keep [`PROCESS_CLEARANCE_M`]
/// from the part and the plate.
const TOOL_LINK: &str = "tool";

/// The least clearance of a configuration: the pair with the least slack.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// The distance between the two shapes (m; 0 when they overlap).
    pub distance_m: f64,
    /// The clearance that pair must keep (m).
    pub required_m: f64,
    /// The arm's link (URDF name).
    pub link: String,
    /// The obstacle.
    pub obstacle: String,
    /// How much closer than required this pair may come on this move (m): how much too close
    /// it already was where the move starts (0 for every other pair).
    pub allowance_m: f64,
}

impl Clearance {
    /// Distance less required clearance, plus the pair's allowance (m): negative when the
    /// pair is too close.
    pub fn slack_m(&self) -> f64 {
        self.distance_m - self.required_m + self.allowance_m
    }
}

/// A pair too close where a move starts, and how much (m): it may back out, coming no closer.
type Allowance = (usize, usize, f64);

/// An obstacle as placed now (BF).
#[derive(Clone)]
struct Body {
    name: String,
    shape: SharedShape,
    bf_from_body: Isometry<Real>,
    body_from_bf: Isometry3<f64>,
    /// Its bounding box in its own frame.
    local_aabb: Aabb,
    /// The tool keeps only [`PROCESS_CLEARANCE_M`] from it.
    process: bool,
}

impl Body {
    fn new(name: &str, shape: SharedShape, bf_from_body: Isometry3<f64>, process: bool) -> Self {
        let local_aabb = shape.compute_local_aabb();
        Body {
            name: name.to_string(),
            shape,
            bf_from_body: bf_from_body.cast::<Real>(),
            body_from_bf: bf_from_body.inverse(),
            local_aabb,
            process,
        }
    }
}

/// One arm shape with its bounding sphere (shape frame), for the quick test.
#[derive(Clone)]
struct ArmPart {
    shape: ArmCollisionShape,
    centre: Point3<f64>,
    radius_m: f64,
    tool: bool,
}

/// The engine's collision model of the cell (see the module's documentation).
#[derive(Clone)]
pub struct CellClearance {
    arm: Vec<ArmPart>,
    /// Per joint, a bound on the distance from its axis to any arm shape beyond it (m).
    reach_m: Vec<f64>,
    fixed: Vec<Body>,
    /// The plate and part as designed (PF), placed by [`CellClearance::place_fixture`].
    plate: Option<(String, Vector3<f64>, Isometry3<f64>)>,
    part_mesh: Option<SharedShape>,
    part_bounds_pf_m: Option<[[f64; 3]; 2]>,
    on_fixture: Vec<Body>,
}

impl std::fmt::Debug for CellClearance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CellClearance")
            .field("arm_shapes", &self.arm.len())
            .field(
                "obstacles",
                &self
                    .fixed
                    .iter()
                    .chain(&self.on_fixture)
                    .map(|b| b.name.as_str())
                    .collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl CellClearance {
    /// The model of `setup`'s cell for `arm` (its tip frame `setup.tip_frame`), the fixture
    /// roughly where it was meant to be put.
    pub fn new(setup: &CellSetup, arm: &OpwArm) -> Result<Self> {
        let tool0 = arm.forward(&[0.0; 6], "tool0")?;
        let tip = arm.forward(&[0.0; 6], &setup.tip_frame)?;
        let tip_from_tool0_m = (tip.translation.vector - tool0.translation.vector).norm();
        let shapes = arm_collision_shapes(&arm.chain, tip_from_tool0_m);
        let arm_parts: Vec<ArmPart> = shapes
            .into_iter()
            .map(|s| {
                let sphere = s.shape.compute_local_bounding_sphere();
                let centre = Point3::from(sphere.center.coords.cast::<f64>());
                ArmPart {
                    centre,
                    radius_m: sphere.radius as f64,
                    tool: s.link == TOOL_LINK,
                    shape: s,
                }
            })
            .collect();
        let reach_m = joint_reach(arm, &arm_parts);
        let fixed = setup
            .boxes
            .iter()
            .filter(|b| !b.on_fixture)
            .map(|b| Body::new(&b.name, cuboid(&b.half_size_m), b.pose, false))
            .collect();
        let plate = setup
            .boxes
            .iter()
            .find(|b| b.on_fixture)
            .map(|b| (b.name.clone(), b.half_size_m, b.pose));
        let part_mesh = if setup.part_triangles_pf_m.is_empty() {
            None
        } else {
            let mut vertices = Vec::new();
            let mut indices = Vec::new();
            for t in &setup.part_triangles_pf_m {
                let base = vertices.len() as u32;
                for c in t {
                    vertices.push(Point3::new(c[0] as Real, c[1] as Real, c[2] as Real));
                }
                indices.push([base, base + 1, base + 2]);
            }
            let mesh = TriMesh::new(vertices, indices).map_err(|e| {
                Error::InvalidModel(format!("the part's mesh cannot be collided: {e:?}"))
            })?;
            Some(SharedShape::new(mesh))
        };
        let mut model = CellClearance {
            arm: arm_parts,
            reach_m,
            fixed,
            plate,
            part_mesh,
            part_bounds_pf_m: setup.part_bounds_pf_m,
            on_fixture: Vec::new(),
        };
        model.place_fixture(&setup.nominal_bf_from_pf, true);
        Ok(model)
    }

    /// Places the plate and the part at `bf_from_pf`: the detected fixture, or, `rough`, a
    /// guess good to a few centimetres (the obstacles then grow by
    /// [`ROUGH_FIXTURE_GROWTH_M`], the part to its grown bounding box).
    pub fn place_fixture(&mut self, bf_from_pf: &Isometry3<f64>, rough: bool) {
        let g = if rough { ROUGH_FIXTURE_GROWTH_M } else { 0.0 };
        let mut out = Vec::new();
        if let Some((name, half, pose)) = &self.plate {
            // The plate lies in PF's x–z plane (its normal is PF y): it grows in its plane.
            let grown = half + Vector3::new(g, 0.0, g);
            out.push(Body::new(name, cuboid(&grown), bf_from_pf * pose, true));
        }
        match (&self.part_mesh, self.part_bounds_pf_m, rough) {
            (Some(mesh), _, false) => out.push(Body::new("part", mesh.clone(), *bf_from_pf, true)),
            (_, Some([lo, hi]), _) => {
                let lo = Vector3::from(lo) - Vector3::repeat(g);
                let hi = Vector3::from(hi) + Vector3::repeat(g);
                let centre = Isometry3::translation(
                    (lo.x + hi.x) / 2.0,
                    (lo.y + hi.y) / 2.0,
                    (lo.z + hi.z) / 2.0,
                );
                out.push(Body::new(
                    "part",
                    cuboid(&((hi - lo) / 2.0)),
                    bf_from_pf * centre,
                    true,
                ));
            }
            (Some(mesh), None, true) => {
                out.push(Body::new("part", mesh.clone(), *bf_from_pf, true))
            }
            (None, None, _) => {}
        }
        self.on_fixture = out;
    }

    /// The names of the obstacles the model holds now.
    pub fn obstacle_names(&self) -> Vec<&str> {
        self.fixed
            .iter()
            .chain(&self.on_fixture)
            .map(|b| b.name.as_str())
            .collect()
    }

    /// The pair with the least slack at joints `q` (rad). A pair parry cannot measure counts
    /// as touching.
    pub fn at(&self, arm: &OpwArm, q: &Joints) -> Clearance {
        self.at_poses(&self.shape_poses(arm, q), &[], &mut PairBounds::default())
    }

    /// Every pair too close at `shape_poses`, with how much too close (m).
    fn too_close(&self, shape_poses: &[Isometry3<f64>]) -> Vec<Allowance> {
        let mut out = Vec::new();
        let n = self.fixed.len() + self.on_fixture.len();
        for (i, part) in self.arm.iter().enumerate() {
            let pose = shape_poses[i].cast::<Real>();
            for j in 0..n {
                let body = self.body(j);
                let d = shape_distance(&pose, &*part.shape.shape, &body.bf_from_body, &*body.shape);
                let short = self.required(part, body) - d;
                if short > 0.0 {
                    out.push((i, j, short));
                }
            }
        }
        out
    }

    fn required(&self, part: &ArmPart, body: &Body) -> f64 {
        if part.tool && body.process {
            PROCESS_CLEARANCE_M
        } else {
            MOVE_CLEARANCE_M
        }
    }

    /// Each arm shape's pose at joints `q` (BF).
    fn shape_poses(&self, arm: &OpwArm, q: &Joints) -> Vec<Isometry3<f64>> {
        let frames = arm.chain.joint_frames(q);
        self.arm
            .iter()
            .map(|p| frames[p.shape.after_joints] * p.shape.joint_from_shape)
            .collect()
    }

    /// [`CellClearance::at`] for the arm shapes at `shape_poses` (BF), the pairs in
    /// `allowed` given their allowance, and what `known` holds of earlier distances along
    /// the same sweep (updated with the distances measured here).
    fn at_poses(
        &self,
        shape_poses: &[Isometry3<f64>],
        allowed: &[Allowance],
        known: &mut PairBounds,
    ) -> Clearance {
        // Every pair's lower bound first (the better of the shape's bounding sphere against
        // the body's box and the pair's last measured distance less the arm's motion since),
        // then exact distances in that order until no bound can beat the best.
        let n_bodies = self.fixed.len() + self.on_fixture.len();
        known.resize(self.arm.len() * n_bodies);
        let mut pairs: Vec<(f64, usize, usize, f64, f64)> = Vec::new();
        let mut poses = Vec::with_capacity(self.arm.len());
        for (i, part) in self.arm.iter().enumerate() {
            let bf_from_shape = shape_poses[i];
            let centre = bf_from_shape * part.centre;
            poses.push(bf_from_shape.cast::<Real>());
            for (j, body) in self.fixed.iter().chain(&self.on_fixture).enumerate() {
                let required = self.required(part, body);
                let allowance = allowed
                    .iter()
                    .find(|a| a.0 == i && a.1 == j)
                    .map_or(0.0, |a| a.2);
                let distance = (aabb_distance(&body.local_aabb, &(body.body_from_bf * centre))
                    - part.radius_m)
                    .max(known.distance_at_least_m(i * n_bodies + j));
                let lower = distance - required + allowance;
                pairs.push((lower, i, j, required, allowance));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<Clearance> = None;
        for (lower, i, j, required, allowance) in pairs {
            let best_slack = best.as_ref().map_or(f64::INFINITY, Clearance::slack_m);
            if lower >= best_slack {
                break;
            }
            let part = &self.arm[i];
            let body = self.body(j);
            let d = shape_distance(
                &poses[i],
                &*part.shape.shape,
                &body.bf_from_body,
                &*body.shape,
            );
            known.measured(i * n_bodies + j, d);
            if d - required + allowance < best_slack {
                best = Some(Clearance {
                    distance_m: d,
                    required_m: required,
                    link: part.shape.link.clone(),
                    obstacle: body.name.clone(),
                    allowance_m: allowance,
                });
            }
        }
        best.unwrap_or(Clearance {
            distance_m: f64::INFINITY,
            required_m: MOVE_CLEARANCE_M,
            link: String::new(),
            obstacle: String::new(),
            allowance_m: 0.0,
        })
    }

    fn body(&self, j: usize) -> &Body {
        self.fixed
            .get(j)
            .unwrap_or_else(|| &self.on_fixture[j - self.fixed.len()])
    }

    /// Checks the swept path through `path` (joint-linear between consecutive entries; the
    /// first is where the arm is). Returns the least clearance among the configurations
    /// looked at, or the first one too close as [`Error::MoveNotClear`] naming `what`, the
    /// link and the obstacle.
    pub fn along(&self, arm: &OpwArm, path: &[Joints], what: &str) -> Result<Clearance> {
        let (Some(first), Some(last)) = (path.first(), path.last()) else {
            return Err(Error::InvalidArgument {
                name: "path".into(),
                message: "is empty".into(),
            });
        };
        let blocked = |c: Clearance, q: &Joints| Error::MoveNotClear {
            what: what.to_string(),
            link: c.link,
            obstacle: c.obstacle,
            distance_mm: c.distance_m * 1e3,
            required_mm: c.required_m * 1e3,
            joints_deg: Box::new(q.map(f64::to_degrees)),
        };
        let mut poses_a = self.shape_poses(arm, first);
        let mut known = PairBounds::default();
        let mut least = self.at_poses(&poses_a, &[], &mut known);
        // A move that starts too close to something (the arm where an earlier, rougher
        // model put less in the way) may back out: those pairs may come no closer.
        let allowed = if least.slack_m() < 0.0 {
            let allowed = self.too_close(&poses_a);
            least = self.at_poses(&poses_a, &allowed, &mut known);
            allowed
        } else {
            Vec::new()
        };
        if least.slack_m() < 0.0 {
            return Err(blocked(least, first));
        }
        // How far (m) any point of the arm may still move before it must be looked at again.
        let mut budget = least.slack_m() + SWEEP_TOLERANCE_M;
        let max_reach = self.reach_m.iter().copied().fold(0.0, f64::max);
        for pair in path.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let sweep = Sweep {
                turn: (0..6).map(|j| (b[j] - a[j]).abs()).sum(),
                rate: (0..6).map(|j| (b[j] - a[j]).abs() * self.reach_m[j]).sum(),
                max_reach,
            };
            let poses_b = self.shape_poses(arm, &b);
            // From the last configuration passed (fraction `t` of the segment, its shapes at
            // `poses_t`), step as far as the budget allows, and look there.
            let mut t = 0.0;
            let mut poses_t = poses_a;
            loop {
                let rest = self.moved_at_most(&sweep, 1.0 - t, &poses_t, &poses_b);
                if rest <= budget {
                    budget -= rest;
                    known.moved_m += rest;
                    break;
                }
                // A step in proportion to the budget, halved until its bound fits (the bound
                // falls with the step, to 0); a spent budget looks where the arm is.
                let mut step = (1.0 - t) * budget / rest;
                let (q, poses_q) = loop {
                    let q = lerp(&a, &b, t + step);
                    let poses_q = self.shape_poses(arm, &q);
                    let moved = self.moved_at_most(&sweep, step, &poses_t, &poses_q);
                    if step == 0.0 || moved <= budget {
                        known.moved_m += moved;
                        break (q, poses_q);
                    }
                    step = if step < 1e-9 { 0.0 } else { step / 2.0 };
                };
                t += step;
                let here = self.at_poses(&poses_q, &allowed, &mut known);
                // Inside a segment a configuration may come within half the tolerance
                // (the budget stays positive); the ends must keep the whole clearance.
                if here.slack_m() < -SWEEP_TOLERANCE_M / 2.0 {
                    return Err(blocked(here, &q));
                }
                budget = here.slack_m() + SWEEP_TOLERANCE_M;
                if here.slack_m() < least.slack_m() {
                    least = here;
                }
                poses_t = poses_q;
            }
            poses_a = poses_b;
        }
        let end = self.at_poses(&self.shape_poses(arm, last), &allowed, &mut known);
        if end.slack_m() < 0.0 {
            return Err(blocked(end, last));
        }
        if end.slack_m() < least.slack_m() {
            least = end;
        }
        Ok(least)
    }
}

/// What one sweep knows of each arm-shape/obstacle pair: its distance (m) when last measured,
/// and how far the arm may have moved by then; a pair is then at least that distance less
/// the arm's motion since (any point of the arm moves at most [`PairBounds::moved_m`] along
/// the sweep).
#[derive(Default)]
struct PairBounds {
    /// Per pair (arm shape × obstacle, row-major): the distance measured and `moved_m` then.
    measured: Vec<Option<(f64, f64)>>,
    /// A bound on how far any point of the arm has moved since the sweep began (m).
    moved_m: f64,
}

impl PairBounds {
    fn resize(&mut self, pairs: usize) {
        self.measured.resize(pairs, None);
    }

    /// A lower bound on pair `k`'s distance now (m; −∞ when never measured).
    fn distance_at_least_m(&self, k: usize) -> f64 {
        self.measured[k].map_or(f64::NEG_INFINITY, |(d, at)| d - (self.moved_m - at))
    }

    fn measured(&mut self, k: usize, distance_m: f64) {
        self.measured[k] = Some((distance_m, self.moved_m));
    }
}

/// One joint-linear segment of a swept path, for bounding how far the arm moves along it.
struct Sweep {
    /// Σ_j |Δq_j| over the whole segment (rad).
    turn: f64,
    /// Σ_j |Δq_j| · reach_j over the whole segment (m).
    rate: f64,
    /// The largest joint reach (m).
    max_reach: f64,
}

impl CellClearance {
    /// A bound (m) on how far any point of any arm shape moves over a `fraction` of `sweep`
    /// from the shapes at `from` to those at `to` (BF): the lesser of the reach bound
    /// (`rate · fraction`) and the largest centre chord plus its radius times the turn, plus
    /// the curve's bulge off the chord (its second derivative is at most 2·turn²·reach, so it
    /// strays at most turn²·reach/4 from the chord).
    fn moved_at_most(
        &self,
        sweep: &Sweep,
        fraction: f64,
        from: &[Isometry3<f64>],
        to: &[Isometry3<f64>],
    ) -> f64 {
        let turn = sweep.turn * fraction;
        let bulge = turn * turn * sweep.max_reach / 4.0;
        let chord = self
            .arm
            .iter()
            .zip(from.iter().zip(to))
            .map(|(p, (pa, pb))| ((pb * p.centre) - (pa * p.centre)).norm() + p.radius_m * turn)
            .fold(0.0, f64::max);
        (chord + bulge).min(sweep.rate * fraction)
    }
}

fn cuboid(half: &Vector3<f64>) -> SharedShape {
    SharedShape::cuboid(half.x as Real, half.y as Real, half.z as Real)
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|j| a[j] + t * (b[j] - a[j]))
}

/// The distance from `p` (BF, m) to the box (0 inside).
fn aabb_distance(aabb: &Aabb, p: &Point3<f64>) -> f64 {
    let d: Vector3<f64> = Vector3::from_fn(|k, _| {
        let (lo, hi) = (aabb.mins[k] as f64, aabb.maxs[k] as f64);
        (lo - p[k]).max(p[k] - hi).max(0.0)
    });
    d.norm()
}

/// For each joint, a bound on how far from its axis any point of an arm shape beyond it can
/// be, whatever the joints (m): the lengths of the chain's joint offsets from it outwards, plus
/// the farthest shape's offset and bounding radius. A point turning by dq about the axis
/// moves at most reach · dq.
fn joint_reach(arm: &OpwArm, parts: &[ArmPart]) -> Vec<f64> {
    let joints = &arm.chain.joints;
    (0..joints.len())
        .map(|j| {
            parts
                .iter()
                .filter(|p| p.shape.after_joints > j)
                .map(|p| {
                    // From joint j's frame to the frame the shape rides on.
                    let chain: f64 = joints[j + 1..p.shape.after_joints]
                        .iter()
                        .map(|k| k.origin.translation.vector.norm())
                        .sum();
                    let local = (p.shape.joint_from_shape * p.centre).coords.norm();
                    chain + local + p.radius_m
                })
                .fold(0.0, f64::max)
        })
        .collect()
}
