//! Physics of the twin (rapier3d, parry3d): the fixture settling on the table, and the tool
//! tip against the part — its distance to the surface and the "ink" it leaves, the drawn path
//! the paper measured with a marker.
//!
//! Rapier works in f32 (its default build, deterministic with `enhanced-determinism`): poses
//! cross the boundary as f64 ↔ f32, a few micrometres at the cell's scale.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use super::arm_dynamics::Obstacle;
use super::mesh::load_mesh;
use super::scene::Scene;
use crate::error::{Error, Result};

/// Where the fixture came to rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettledFixture {
    /// The settled pose (PF → BF).
    pub bf_from_pf: Isometry3<f64>,
    /// Simulated time until it slept (s).
    pub settle_time_s: f64,
}

/// Drops the fixture plate onto the table from `start` (PF → BF) lifted by `drop_height_m`,
/// and simulates until it sleeps (at most 10 s of simulated time). The plate is a cuboid of
/// the scene's size, 8 kg; the table a fixed cuboid. Errors if it falls off the table or does
/// not come to rest.
pub fn settle_fixture(
    scene: &Scene,
    start: &Isometry3<f64>,
    drop_height_m: f64,
) -> Result<SettledFixture> {
    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let t = &scene.table;
    let table_body = bodies.insert(
        RigidBodyBuilder::fixed()
            .translation(vector![
                t.top_centre_m[0] as f32,
                t.top_centre_m[1] as f32,
                (t.top_centre_m[2] - t.size_m[2] / 2.0) as f32
            ])
            .build(),
    );
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(
            (t.size_m[0] / 2.0) as f32,
            (t.size_m[1] / 2.0) as f32,
            (t.size_m[2] / 2.0) as f32,
        )
        .friction(0.8)
        .build(),
        table_body,
        &mut bodies,
    );
    let f = &scene.fixture;
    let lifted = Isometry3::translation(0.0, 0.0, drop_height_m) * start;
    let plate_body = bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(lifted.cast::<f32>())
            .build(),
    );
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(
            (f.plate_size_m[0] / 2.0) as f32,
            (f.plate_size_m[1] / 2.0) as f32,
            (f.plate_size_m[2] / 2.0) as f32,
        )
        .translation(vector![
            f.plate_centre_pf_m[0] as f32,
            f.plate_centre_pf_m[1] as f32,
            f.plate_centre_pf_m[2] as f32
        ])
        .mass(8.0)
        .friction(0.8)
        .build(),
        plate_body,
        &mut bodies,
    );
    // The cell's objects are centimetres: with rapier's default length unit (1 m) contacts may
    // sink by ~1 mm, which would be a wrong fixture height.
    let params = IntegrationParameters {
        dt: 1.0 / 240.0,
        length_unit: 0.01,
        ..Default::default()
    };
    let mut pipeline = PhysicsPipeline::new();
    let mut islands = IslandManager::new();
    let mut broad = BroadPhaseBvh::new();
    let mut narrow = NarrowPhase::new();
    let mut impulse = ImpulseJointSet::new();
    let mut multibody = MultibodyJointSet::new();
    let mut ccd = CCDSolver::new();
    let gravity = vector![0.0, 0.0, -9.81];
    let steps_max = (10.0 / params.dt) as usize;
    for k in 0..steps_max {
        pipeline.step(
            &gravity,
            &params,
            &mut islands,
            &mut broad,
            &mut narrow,
            &mut bodies,
            &mut colliders,
            &mut impulse,
            &mut multibody,
            &mut ccd,
            &(),
            &(),
        );
        let b = &bodies[plate_body];
        if b.translation().z < (t.top_centre_m[2] - 0.2) as f32 {
            return Err(Error::InvalidArgument {
                name: "fixture placement".into(),
                message: "the fixture fell off the table".into(),
            });
        }
        if b.is_sleeping() {
            return Ok(SettledFixture {
                bf_from_pf: b.position().cast::<f64>(),
                settle_time_s: (k + 1) as f64 * params.dt as f64,
            });
        }
    }
    Err(Error::InvalidArgument {
        name: "fixture placement".into(),
        message: "the fixture did not come to rest within 10 s".into(),
    })
}

/// The part's surface, for distance queries from the tool tip (PF, m).
pub struct PartSurface {
    mesh: TriMesh,
}

impl std::fmt::Debug for PartSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartSurface")
            .field("triangles", &self.mesh.indices().len())
            .finish()
    }
}

/// A point of ink: where the tip touched the part (PF, m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct InkDot {
    /// The touched surface point (PF).
    pub point_pf: Vector3<f64>,
    /// The tip's signed height above the surface there (m; negative: pressed in).
    pub height_m: f64,
}

impl PartSurface {
    /// The scene's part mesh as a parry triangle mesh.
    pub fn from_scene(scene: &Scene) -> Result<Self> {
        let path = scene.resolve(&scene.part.mesh);
        let tris = load_mesh(&path)?;
        let mut vertices = Vec::with_capacity(3 * tris.len());
        let mut indices = Vec::with_capacity(tris.len());
        for (t, _) in tris.iter() {
            let base = vertices.len() as u32;
            vertices.extend(
                t.iter()
                    .map(|v| Point3::new(v.x as f32, v.y as f32, v.z as f32)),
            );
            indices.push([base, base + 1, base + 2]);
        }
        let mesh = TriMesh::new(vertices, indices).map_err(|e| Error::Parse {
            path,
            line: 0,
            message: format!("not a usable triangle mesh: {e:?}"),
        })?;
        Ok(PartSurface { mesh })
    }

    /// The part's mesh as a shape for rapier (PF, m).
    pub fn shape(&self) -> SharedShape {
        SharedShape::new(self.mesh.clone())
    }

    /// The part's bounding box in PF: (min, max) corners (m).
    pub fn bounds_pf(&self) -> [[f64; 3]; 2] {
        let b = self.mesh.local_aabb();
        [
            [b.mins.x as f64, b.mins.y as f64, b.mins.z as f64],
            [b.maxs.x as f64, b.maxs.y as f64, b.maxs.z as f64],
        ]
    }

    /// Distance (m) from a point in PF to the part's surface, and the closest surface point.
    pub fn closest(&self, p_pf: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let q = Point3::new(p_pf.x as f32, p_pf.y as f32, p_pf.z as f32);
        let proj = self.mesh.project_local_point(&q, false);
        let c = proj.point.coords.cast::<f64>();
        ((c - p_pf).norm(), c)
    }

    /// The ink of a tip path (BF, m): every sample within `contact_m` of the surface leaves a
    /// dot at the closest surface point. `bf_from_pf` is the true fixture pose.
    pub fn ink(
        &self,
        tip_path_bf: &[Vector3<f64>],
        bf_from_pf: &Isometry3<f64>,
        contact_m: f64,
    ) -> Vec<InkDot> {
        let pf_from_bf = bf_from_pf.inverse();
        tip_path_bf
            .iter()
            .filter_map(|p| {
                let p_pf = (pf_from_bf * Point3::from(*p)).coords;
                let (d, c) = self.closest(&p_pf);
                (d <= contact_m).then_some(InkDot {
                    point_pf: c,
                    height_m: d,
                })
            })
            .collect()
    }
}

/// What the arm may run into in the cell (BF): the table, the fixture plate and the part at
/// the fixture's TRUE pose `bf_from_pf`, and the scene's `[[obstacles]]` (keep-out zones
/// too: a touch of one is counted as a collision). (The cues are printed on the plate.)
pub fn cell_obstacles(
    scene: &Scene,
    part: &PartSurface,
    bf_from_pf: &Isometry3<f64>,
) -> Vec<Obstacle> {
    // The design's boxes, as the engine's collision model holds them, placed by the truth.
    let mut out: Vec<Obstacle> = scene
        .design()
        .setup_boxes()
        .into_iter()
        .map(|b| Obstacle {
            name: b.name,
            shape: SharedShape::cuboid(
                b.half_size_m.x as f32,
                b.half_size_m.y as f32,
                b.half_size_m.z as f32,
            ),
            bf_from_obstacle: if b.on_fixture {
                bf_from_pf * b.pose
            } else {
                b.pose
            },
        })
        .collect();
    out.push(Obstacle {
        name: "part".into(),
        shape: part.shape(),
        bf_from_obstacle: *bf_from_pf,
    });
    out
}
