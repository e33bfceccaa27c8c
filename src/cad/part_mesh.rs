//! The part's surface from its CAD mesh: loaded (OBJ or STL) in its declared unit, welded,
//! checked (not empty, a closed manifold with consistently wound faces, a plausible size for the
//! unit), with smooth normals for projecting bead points onto it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Unit, Vector3};
use rapier3d::parry::shape::{CompositeShapeRef, TriMesh};

use super::stl::read_stl;
use super::units::LengthUnit;
use crate::error::{Error, Result};

/// Faces meeting at less than this angle share their vertex normals (a curved surface drawn
/// with facets); at a sharper edge each side keeps its own.
pub const CREASE_ANGLE_DEG: f64 = 30.0;

/// Welding grid (m): vertices closer than this are one.
const WELD_M: f64 = 1e-7;

/// The part's triangle mesh in PF (m).
pub struct PartMesh {
    path: PathBuf,
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    face_normals: Vec<Unit<Vector3<f64>>>,
    /// Per triangle, the smooth normal at each corner.
    corner_normals: Vec<[Vector3<f64>; 3]>,
    trimesh: TriMesh,
}

impl std::fmt::Debug for PartMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartMesh")
            .field("path", &self.path)
            .field("vertices", &self.vertices.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

/// The closest point of the surface to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// The surface point (PF, m).
    pub point_pf: Vector3<f64>,
    /// The outward surface normal there (PF; smooth across facets of a curved region).
    pub normal_pf: Unit<Vector3<f64>>,
    /// The query point's distance from the surface (m).
    pub distance_m: f64,
    /// The triangle it lies on.
    pub triangle: usize,
}

impl PartMesh {
    /// Loads `path` (`.obj` or `.stl`, by extension) whose coordinates are in `unit`.
    pub fn load(path: &Path, unit: LengthUnit) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        let raw: Vec<[Vector3<f64>; 3]> = match ext.as_deref() {
            Some("stl") => read_stl(path)?,
            Some("obj") => read_obj(path)?,
            _ => {
                return Err(Error::Parse {
                    path: path.to_path_buf(),
                    line: 0,
                    message: "not a mesh this reads (`.obj` or `.stl`)".into(),
                })
            }
        };
        let k = unit.metres();
        let tris = raw
            .into_iter()
            .map(|t| t.map(|v| v * k))
            .collect::<Vec<_>>();
        Self::from_triangles(path, &tris, unit)
    }

    /// A mesh from triangles already in metres (`path` and `unit` only for errors).
    pub fn from_triangles(
        path: &Path,
        tris: &[[Vector3<f64>; 3]],
        unit: LengthUnit,
    ) -> Result<Self> {
        let err = |message: String| Error::Parse {
            path: path.to_path_buf(),
            line: 0,
            message,
        };
        if tris.is_empty() {
            return Err(err("the mesh is empty (no triangles)".into()));
        }
        if let Some(t) = tris
            .iter()
            .find(|t| t.iter().any(|v| !v.iter().all(|x| x.is_finite())))
        {
            return Err(err(format!("a vertex is not finite: {:?}", t)));
        }
        // Weld.
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut vertices: Vec<Point3<f64>> = Vec::new();
        let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(tris.len());
        for t in tris {
            let ids = t.map(|v| {
                let key = [0, 1, 2].map(|i| (v[i] / WELD_M).round() as i64);
                *index.entry(key).or_insert_with(|| {
                    vertices.push(Point3::from(v));
                    (vertices.len() - 1) as u32
                })
            });
            // Degenerate triangles (two corners welded, or no area) carry no surface.
            if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
                continue;
            }
            let [a, b, c] = ids.map(|i| vertices[i as usize]);
            if (b - a).cross(&(c - a)).norm() <= 1e-18 {
                continue;
            }
            triangles.push(ids);
        }
        if triangles.is_empty() {
            return Err(err("every triangle of the mesh is degenerate".into()));
        }
        // Size against the unit.
        let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
        for v in &vertices {
            lo = lo.inf(&v.coords);
            hi = hi.sup(&v.coords);
        }
        let extent = (hi - lo).max();
        if !(0.001..=10.0).contains(&extent) {
            return Err(err(format!(
                "the part spans {:.6} m read in `{}`: is the declared unit right?",
                extent,
                unit.symbol()
            )));
        }
        // A closed manifold: every edge on exactly two faces, run once each way.
        let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
        for (f, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                edges
                    .entry((a.min(b), a.max(b)))
                    .or_default()
                    .push((f, a < b));
            }
        }
        let mut sorted: Vec<_> = edges.iter().collect();
        sorted.sort_by_key(|(k, _)| **k);
        for ((a, b), uses) in sorted {
            let at = |i: u32| vertices[i as usize].coords / unit.metres();
            if uses.len() > 2 {
                return Err(err(format!(
                    "not a manifold: the edge from {:?} to {:?} ({}) is shared by {} faces",
                    at(*a).as_slice(),
                    at(*b).as_slice(),
                    unit.symbol(),
                    uses.len()
                )));
            }
            if uses.len() == 1 {
                let open = edges.values().filter(|u| u.len() == 1).count();
                return Err(err(format!(
                    "not closed: the edge from {:?} to {:?} ({}) is on one face only ({open} such \
                     edges): a part is a solid, its surface without holes (a face missing, or \
                     the file cut short?)",
                    at(*a).as_slice(),
                    at(*b).as_slice(),
                    unit.symbol(),
                )));
            }
            if uses.len() == 2 && uses[0].1 == uses[1].1 {
                return Err(err(format!(
                    "faces {} and {} are wound inconsistently across the edge from {:?} to {:?} ({})",
                    uses[0].0,
                    uses[1].0,
                    at(*a).as_slice(),
                    at(*b).as_slice(),
                    unit.symbol()
                )));
            }
        }
        // Normals: per face, then per corner averaged over the faces around the vertex within
        // the crease angle (area-weighted).
        let face_area_normals: Vec<Vector3<f64>> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                (b - a).cross(&(c - a))
            })
            .collect();
        let face_normals: Vec<Unit<Vector3<f64>>> = face_area_normals
            .iter()
            .map(|n| Unit::new_normalize(*n))
            .collect();
        let mut around: Vec<Vec<usize>> = vec![Vec::new(); vertices.len()];
        for (f, t) in triangles.iter().enumerate() {
            for &v in t {
                around[v as usize].push(f);
            }
        }
        let cos_crease = CREASE_ANGLE_DEG.to_radians().cos();
        let corner_normals = triangles
            .iter()
            .enumerate()
            .map(|(f, t)| {
                t.map(|v| {
                    let mut n = Vector3::zeros();
                    for &g in &around[v as usize] {
                        if face_normals[g].dot(&face_normals[f]) >= cos_crease {
                            n += face_area_normals[g];
                        }
                    }
                    n.normalize()
                })
            })
            .collect();
        let trimesh = TriMesh::new(
            vertices.iter().map(|v| v.cast::<f32>()).collect(),
            triangles.clone(),
        )
        .map_err(|e| err(format!("not a usable triangle mesh: {e:?}")))?;
        Ok(PartMesh {
            path: path.to_path_buf(),
            vertices,
            triangles,
            face_normals,
            corner_normals,
            trimesh,
        })
    }

    /// The axis-aligned box around the mesh in PF (m): `[min, max]`.
    pub fn bounds_pf(&self) -> [[f64; 3]; 2] {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for v in &self.vertices {
            for a in 0..3 {
                lo[a] = lo[a].min(v[a]);
                hi[a] = hi[a].max(v[a]);
            }
        }
        [lo, hi]
    }

    /// The file it came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every (non-degenerate) triangle's corners (PF, m).
    pub fn triangles_pf(&self) -> Vec<[[f64; 3]; 3]> {
        self.triangles
            .iter()
            .map(|t| t.map(|i| self.vertices[i as usize].coords.into()))
            .collect()
    }

    /// Number of (non-degenerate) triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The flat normal of triangle `t` (outward by the faces' winding).
    pub fn face_normal(&self, t: usize) -> Unit<Vector3<f64>> {
        self.face_normals[t]
    }

    /// The closest point of the surface to `p_pf` (m), with its smooth normal: the corner
    /// normals of its triangle interpolated barycentrically. The search is parry's (its
    /// bounding-volume tree); the point is then refined in f64 on that triangle.
    pub fn closest(&self, p_pf: &Vector3<f64>) -> SurfacePoint {
        let q = Point3::from(p_pf.cast::<f32>());
        let (id, _) = CompositeShapeRef(&self.trimesh).project_local_point_and_get_feature(&q);
        let t = id as usize;
        let [a, b, c] = self.triangles[t].map(|i| self.vertices[i as usize].coords);
        let (x, w) = closest_on_triangle(p_pf, &a, &b, &c);
        let n = self.corner_normals[t];
        let normal = Unit::new_normalize(n[0] * w[0] + n[1] * w[1] + n[2] * w[2]);
        SurfacePoint {
            point_pf: x,
            normal_pf: normal,
            distance_m: (p_pf - x).norm(),
            triangle: t,
        }
    }
}

/// The point of triangle (a, b, c) closest to `p`, and its barycentric weights. (Ericson,
/// Real-Time Collision Detection, 5.1.5: the Voronoi regions of the corners, edges and face.)
fn closest_on_triangle(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> (Vector3<f64>, [f64; 3]) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// The triangles of an OBJ file (through `tobj`), in its units.
fn read_obj(path: &Path) -> Result<Vec<[Vector3<f64>; 3]>> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        message: format!("cannot read the mesh: {e}"),
    })?;
    let mut out = Vec::new();
    for m in &models {
        let p = &m.mesh.positions;
        let v = |i: u32| {
            let i = 3 * i as usize;
            Vector3::new(p[i] as f64, p[i + 1] as f64, p[i + 2] as f64)
        };
        for f in m.mesh.indices.chunks_exact(3) {
            out.push([v(f[0]), v(f[1]), v(f[2])]);
        }
    }
    Ok(out)
}
