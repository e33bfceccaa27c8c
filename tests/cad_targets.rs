//! Targets from CAD: the bracket's mesh (OBJ, and the same part written as binary and ASCII
//! STL in millimetres) and its glue path give targets on the surface plus standoff, tool axes
//! along the surface normal, an arc on the bend and lines on the flat and the flange; bad
//! meshes and paths are errors that name what is wrong.
//!
//! The reference is the bracket's analytic geometry, independent of the mesh code: the flat
//! top is the plane y = 2 mm; the bend's top surface the cylinder of radius 58 mm about the
//! axis x = 200 mm, y = 60 mm (along PF z); the flange the plane through the bend's end at
//! 60° (tests/cad_bracket.rs generates the mesh from the same numbers). The facets of the bend
//! (2.5° each) sit up to 14 µm inside that cylinder, so positions are checked against the
//! mesh's own surface (parry's projection, another implementation than ours) and against the
//! analytic one within the facets' depth.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use teachless::cad::{
    extract_targets, fit_circle, split_lines_and_arcs, BeadPiece, GluePath, LengthUnit, PartMesh,
};
use teachless::engine::Motion;
use teachless::sim::{PartSurface, Scene};

const T: f64 = 0.002;
const R: f64 = 0.060;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped path, untilted (tool square to the surface) unless a test says otherwise.
fn bracket() -> (PartMesh, GluePath) {
    let mut path = GluePath::load(&root().join("cad/bracket.path.toml")).unwrap();
    path.tilt_deg = 0.0;
    let mesh = PartMesh::load(&path.part_path(), path.unit).unwrap();
    (mesh, path)
}

/// The analytic top surface's outward normal and signed height of `p` above it (PF, m).
fn analytic_top(p: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let a_end = 60f64.to_radians();
    let axis = Vector3::new(0.200, R, p.z);
    if p.x <= 0.200 {
        (Vector3::y(), p.y - T)
    } else {
        let r = p - axis;
        let ang = r.x.atan2(-r.y);
        if ang <= a_end {
            (-r.normalize(), (R - T) - r.norm())
        } else {
            let n = Vector3::new(-a_end.sin(), a_end.cos(), 0.0);
            let end = Vector3::new(
                0.200 + (R - T) * a_end.sin(),
                R - (R - T) * a_end.cos(),
                p.z,
            );
            (n, (p - end).dot(&n))
        }
    }
}

#[test]
fn bracket_targets_lie_on_the_surface_with_the_tool_along_the_normal() {
    let (mesh, path) = bracket();
    let e = extract_targets(&mesh, &path).unwrap();
    assert!(e.targets.len() >= 15, "{} targets", e.targets.len());
    let part =
        PartSurface::from_scene(&Scene::load(&root().join("scenes/glue_cell.toml")).unwrap())
            .unwrap();
    let mut worst: f64 = 0.0;
    for (t, p) in e.targets.iter().zip(&e.points) {
        let tip = Vector3::from(t.position_pf_m);
        // On the mesh (parry's own projection): standoff within 0.01 mm.
        let (d, _) = part.closest(&tip);
        assert!(
            (d - path.standoff_m).abs() < 1e-5,
            "{}: {:.4} mm above the mesh",
            t.id,
            d * 1e3
        );
        // On the analytic surface: standoff within the facets' depth (14 µm) plus 0.01 mm.
        let (n, h) = analytic_top(&p.surface_pf);
        assert!(
            h.abs() < 2.4e-5,
            "{}: {:.4} mm off the analytic surface",
            t.id,
            h * 1e3
        );
        // The tool axis against the normal (tilt 0 in the shipped path): within 0.1°, except
        // where the flat meets the bend and the bend the flange: there the mesh's vertex joins
        // a flat face to a facet 1.25° off and cannot tell that the bend starts tangent; its
        // smooth normal is 0.28° and 0.37° off there (measured; a facet's normal would be
        // 1.25° off).
        let z = Vector3::from(t.tool_z_pf);
        let angle = z.angle(&-n).to_degrees();
        let junction = [0.200, 0.200 + (R - T) * 60f64.to_radians().sin()]
            .iter()
            .any(|x| (p.surface_pf.x - x).abs() < 1e-6);
        let limit = if junction { 0.4 } else { 0.1 };
        assert!(
            angle < limit,
            "{}: tool axis {angle:.3}° off the normal",
            t.id
        );
        worst = worst.max(if junction { 0.0 } else { angle });
    }
    eprintln!("tool axes within {worst:.4}° of the analytic normal away from the junctions");
    // A line on the flat, an arc on the bend (radius 58 − 3 mm about the bend's axis), a line
    // on the flange.
    assert_eq!(e.pieces.len(), 3, "{:?}", e.pieces);
    assert!(matches!(e.pieces[0], BeadPiece::Line { .. }));
    assert!(matches!(e.pieces[2], BeadPiece::Line { .. }));
    match e.pieces[1] {
        BeadPiece::Arc {
            centre,
            radius,
            start,
            end,
            ..
        } => {
            assert!(
                (radius - (R - T - path.standoff_m)).abs() < 2e-5,
                "radius {radius}"
            );
            assert!((centre.xy() - nalgebra::Vector2::new(0.200, R)).norm() < 2e-5);
            assert!(e.points[start].surface_pf.x <= 0.2000001);
            assert!(e.points[end].segment == 2);
            // The arc runs as whole MoveC pairs.
            for k in start + 1..=end {
                let want = if (k - start) % 2 == 1 {
                    Motion::ArcVia
                } else {
                    Motion::ArcEnd
                };
                assert_eq!(e.targets[k].motion, want, "{}", e.targets[k].id);
            }
        }
        other => panic!("expected an arc on the bend, got {other:?}"),
    }
    let (arc_start, _) = e.pieces[1].range();
    assert!(e.targets[..=arc_start]
        .iter()
        .all(|t| t.motion == Motion::Line));
}

#[test]
fn tilt_turns_the_tool_about_the_travel_direction() {
    let (mesh, mut path) = bracket();
    path.tilt_deg = 30.0;
    let e = extract_targets(&mesh, &path).unwrap();
    // On the flat, travelling +x with the surface facing +y: towards travel × normal = +z.
    let z = Vector3::from(e.targets[2].tool_z_pf);
    assert!(
        (z - Vector3::new(0.0, -30f64.to_radians().cos(), 0.5)).norm() < 1e-9,
        "{z:?}"
    );
}

/// Writes the bracket's triangles as an STL file in millimetres (binary or ASCII).
fn write_stl(path: &Path, mesh_obj: &Path, binary: bool) {
    let text = std::fs::read_to_string(mesh_obj).unwrap();
    let mut v = Vec::new();
    let mut tris = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first() {
            Some(&"v") => v.push([1, 2, 3].map(|i| w[i].parse::<f64>().unwrap() * 1e3)),
            Some(&"f") => tris.push([1, 2, 3].map(|i| w[i].parse::<usize>().unwrap() - 1)),
            _ => {}
        }
    }
    if binary {
        let mut b = vec![0u8; 80];
        b.extend((tris.len() as u32).to_le_bytes());
        for t in &tris {
            b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
            for &i in t {
                b.extend(v[i].iter().flat_map(|x| (*x as f32).to_le_bytes()));
            }
            b.extend([0u8; 2]);
        }
        std::fs::write(path, b).unwrap();
    } else {
        let mut s = String::from("solid bracket\n");
        for t in &tris {
            s += "facet normal 0 0 0\n outer loop\n";
            for &i in t {
                s += &format!("  vertex {} {} {}\n", v[i][0], v[i][1], v[i][2]);
            }
            s += " endloop\nendfacet\n";
        }
        s += "endsolid bracket\n";
        std::fs::write(path, s).unwrap();
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-cad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn the_same_part_in_millimetre_stl_gives_the_same_targets() {
    let (mesh, path) = bracket();
    let want = extract_targets(&mesh, &path).unwrap();
    for binary in [true, false] {
        let stl = tmp(if binary { "b.stl" } else { "a.stl" });
        write_stl(&stl, &path.part_path(), binary);
        let m = PartMesh::load(&stl, LengthUnit::Millimetre).unwrap();
        let got = extract_targets(&m, &path).unwrap();
        assert_eq!(got.targets.len(), want.targets.len());
        for (a, b) in got.targets.iter().zip(&want.targets) {
            let d = (Vector3::from(a.position_pf_m) - Vector3::from(b.position_pf_m)).norm();
            assert!(d < 1e-6, "{}: {d} m apart (binary {binary})", a.id);
            assert_eq!(a.motion, b.motion);
        }
        // Read as metres, the part would be 150 m long: the unit is questioned.
        let err = PartMesh::load(&stl, LengthUnit::Metre)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unit"), "{err}");
    }
}

#[test]
fn bad_meshes_are_named_errors() {
    let empty = tmp("empty.stl");
    std::fs::write(&empty, "solid x\nendsolid x\n").unwrap();
    let err = PartMesh::load(&empty, LengthUnit::Metre)
        .unwrap_err()
        .to_string();
    assert!(err.contains("empty") && err.contains("empty.stl"), "{err}");
    // Three triangles on one edge: not a manifold.
    let fan = tmp("fan.stl");
    let mut s = String::from("solid fan\n");
    for z in [0.1, -0.1, 0.05] {
        s += &format!(
            "facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0.05 0.05 {z}\nendloop\nendfacet\n"
        );
    }
    std::fs::write(&fan, s + "endsolid fan\n").unwrap();
    let err = PartMesh::load(&fan, LengthUnit::Metre)
        .unwrap_err()
        .to_string();
    assert!(err.contains("manifold"), "{err}");
    // A truncated facet, and a file that is neither.
    let cut = tmp("cut.stl");
    std::fs::write(
        &cut,
        "solid c\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n",
    )
    .unwrap();
    let err = PartMesh::load(&cut, LengthUnit::Metre)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cut.stl:6") && err.contains("2 vertices"),
        "{err}"
    );
    let junk = tmp("junk.stl");
    std::fs::write(&junk, [0xFFu8, 0x00, 0x13]).unwrap();
    assert!(PartMesh::load(&junk, LengthUnit::Metre).is_err());
    let other = tmp("part.step");
    std::fs::write(&other, "ISO-10303-21;").unwrap();
    let err = PartMesh::load(&other, LengthUnit::Metre)
        .unwrap_err()
        .to_string();
    assert!(err.contains(".obj") && err.contains(".stl"), "{err}");
}

#[test]
fn a_path_point_off_the_part_is_named() {
    let (mesh, mut path) = bracket();
    // Run the flat's line 40 mm past the part's start (x = 120 mm).
    path.segments[0] = teachless::cad::PathSegmentSpec::Line {
        from_pf_m: [0.080, 0.002, 0.09],
        to_pf_m: [0.200, 0.002, 0.09],
    };
    let err = extract_targets(&mesh, &path).unwrap_err().to_string();
    assert!(
        err.contains("segments[1]") && err.contains("off the part") && err.contains("bead point 1"),
        "{err}"
    );
    // A bad key in the file names the key.
    let text = std::fs::read_to_string(root().join("cad/bracket.path.toml")).unwrap();
    let bad = root()
        .join("cad")
        .join(format!(".test-path-{}.toml", std::process::id()));
    std::fs::write(
        &bad,
        text.replace("standoff_m = 0.003", "standoff_m = -1.0"),
    )
    .unwrap();
    let err = GluePath::load(&bad).unwrap_err().to_string();
    let _ = std::fs::remove_file(&bad);
    assert!(err.contains("standoff_m"), "{err}");
    // A path file that does not say the mesh's unit is refused, naming the key.
    std::fs::write(&bad, text.replace("unit = \"m\"\n", "")).unwrap();
    let err = GluePath::load(&bad).unwrap_err().to_string();
    let _ = std::fs::remove_file(&bad);
    assert!(err.contains("unit"), "{err}");
}

#[test]
fn reverse_travels_the_bead_backwards() {
    let (mesh, mut path) = bracket();
    let forward = extract_targets(&mesh, &path).unwrap();
    path.reverse = true;
    let back = extract_targets(&mesh, &path).unwrap();
    let n = forward.targets.len();
    assert_eq!(back.targets.len(), n);
    for k in 0..n {
        let (a, b) = (&forward.points[k], &back.points[n - 1 - k]);
        assert!((a.tip_pf - b.tip_pf).norm() < 1e-12);
        assert!((a.travel_pf.into_inner() + b.travel_pf.into_inner()).norm() < 1e-9);
    }
    // Still a line, an arc and a line, the arc's MoveC pairs in the new order.
    assert_eq!(back.pieces.len(), 3);
    assert!(matches!(back.pieces[1], BeadPiece::Arc { .. }));
}

#[test]
fn an_unreachable_orientation_is_named() {
    let (mesh, mut path) = bracket();
    path.tilt_deg = 0.0;
    let mut e = extract_targets(&mesh, &path).unwrap();
    // Point the tool up out of the part at one target: no arm solution.
    e.targets[4].tool_z_pf = [0.0, 1.0, 0.0];
    let scene = Scene::load(&root().join("scenes/glue_cell.toml")).unwrap();
    let err = teachless::cli::targets::check_reach(&scene, &e)
        .unwrap_err()
        .to_string();
    assert!(err.contains("bead05") && err.contains("reach"), "{err}");
    e.targets[4].tool_z_pf = [0.0, -1.0, 0.0];
    teachless::cli::targets::check_reach(&scene, &e).unwrap();
}

#[test]
fn lines_and_arcs_are_told_apart() {
    // Circle through three points: the unit circle.
    let (c, r, axis) = fit_circle(
        &Vector3::new(1.0, 0.0, 0.0),
        &Vector3::new(0.0, 1.0, 0.0),
        &Vector3::new(-1.0, 0.0, 0.0),
    )
    .unwrap();
    assert!(c.norm() < 1e-12 && (r - 1.0).abs() < 1e-12 && (axis.z - 1.0).abs() < 1e-12);
    assert!(fit_circle(&Vector3::zeros(), &Vector3::x(), &(2.0 * Vector3::x())).is_none());
    // Ten points on a line, then ten on a quarter circle tangent to it.
    let mut pts: Vec<Vector3<f64>> = (0..10)
        .map(|k| Vector3::new(k as f64 * 0.01, 0.0, 0.0))
        .collect();
    for k in 1..=10 {
        let a = std::f64::consts::FRAC_PI_2 * k as f64 / 10.0;
        pts.push(Vector3::new(
            0.09 + 0.05 * a.sin(),
            0.05 - 0.05 * a.cos(),
            0.0,
        ));
    }
    let pieces = split_lines_and_arcs(&pts, 1e-6);
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    assert_eq!(pieces[0], BeadPiece::Line { start: 0, end: 9 });
    match pieces[1] {
        BeadPiece::Arc {
            start, end, radius, ..
        } => {
            assert_eq!((start, end), (9, 19));
            assert!((radius - 0.05).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
}

/// Consecutive segments must meet: a 10 mm gap between two was bridged by a straight move,
/// gluing over it, without a word. 0.05 mm is within the joint tolerance (0.1 mm).
#[test]
fn a_gap_between_segments_is_named() {
    let text = std::fs::read_to_string(root().join("cad/bracket.path.toml")).unwrap();
    let file = root()
        .join("cad")
        .join(format!(".test-gap-{}.toml", std::process::id()));
    let gapped = text.replacen(
        "from_pf_m = [0.250229, 0.031000, 0.090000]",
        "from_pf_m = [0.250229, 0.041000, 0.090000]",
        1,
    );
    assert_ne!(gapped, text);
    std::fs::write(&file, gapped).unwrap();
    let err = GluePath::load(&file).unwrap_err().to_string();
    assert!(
        err.contains("segments[3]") && err.contains("10.00 mm") && err.contains("segments[2]"),
        "{err}"
    );
    let close = text.replacen(
        "from_pf_m = [0.250229, 0.031000, 0.090000]",
        "from_pf_m = [0.250229, 0.031050, 0.090000]",
        1,
    );
    std::fs::write(&file, close).unwrap();
    let ok = GluePath::load(&file);
    let _ = std::fs::remove_file(&file);
    ok.unwrap();
}

/// A part with one face missing, and an ASCII STL cut between two facets (whole facet by
/// facet, only its `endsolid` missing), were accepted: the error came later and blamed the
/// path file. Both are named errors now.
#[test]
fn an_open_mesh_and_an_stl_cut_between_facets_are_named() {
    let (_, path) = bracket();
    let obj = std::fs::read_to_string(path.part_path()).unwrap();
    let first_face = obj.lines().position(|l| l.starts_with("f ")).unwrap();
    let open: String = obj
        .lines()
        .enumerate()
        .filter(|(i, _)| *i != first_face)
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let file = tmp("open.obj");
    std::fs::write(&file, open).unwrap();
    let err = PartMesh::load(&file, LengthUnit::Metre)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not closed") && err.contains("3 such edges"),
        "{err}"
    );
    let stl = tmp("whole.stl");
    write_stl(&stl, &path.part_path(), false);
    let text = std::fs::read_to_string(&stl).unwrap();
    PartMesh::load(&stl, LengthUnit::Millimetre).unwrap();
    let cut_at = text.find("endfacet\n").unwrap() + "endfacet\n".len();
    let cut = tmp("cut-between.stl");
    std::fs::write(&cut, &text[..cut_at]).unwrap();
    let err = PartMesh::load(&cut, LengthUnit::Millimetre)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cut-between.stl:") && err.contains("without `endsolid`"),
        "{err}"
    );
}
