//! The shipped part, `cad/bracket.obj`, and its glue path, `cad/bracket.path.toml`.
//!
//! A bent sheet-metal bracket (2 mm steel) like the paper's trim part: a flat region on the
//! fixture plate, a 60° bend of 60 mm radius, and an inclined flange. Made by `make_bracket`
//! below (profile in the xy-plane of PF, extruded along z); this test checks that the shipped
//! files are exactly its output — rewrite them with
//! `TEACHLESS_REGENERATE=1 cargo test --release cad_bracket::` — and checks the geometry.

use crate::common;

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Vector3;

const T: f64 = 0.002; // sheet thickness (m)
const R: f64 = 0.060; // bend radius of the bottom (outer) surface (m)
const BEND_DEG: f64 = 60.0;
const X0: f64 = 0.12; // start of the flat region (PF x, m)
const X1: f64 = 0.20; // start of the bend
const FLANGE: f64 = 0.040; // flange length (m)
const Z0: f64 = 0.05; // width along PF z (m)
const Z1: f64 = 0.13;
const Z_PATH: f64 = 0.09; // the bead's line along the middle

/// A profile curve: (PF x, PF y) points (m).
type Curve = Vec<(f64, f64)>;

/// The bottom and top profile curves, from the flat's start to the flange's end.
fn profile() -> (Curve, Curve) {
    let (mut bottom, mut top) = (Vec::new(), Vec::new());
    for k in 0..8 {
        let x = X0 + (X1 - X0) * k as f64 / 8.0;
        bottom.push((x, 0.0));
        top.push((x, T));
    }
    let a_end = BEND_DEG.to_radians();
    for k in 0..=24 {
        let a = a_end * k as f64 / 24.0;
        bottom.push((X1 + R * a.sin(), R - R * a.cos()));
        top.push((X1 + (R - T) * a.sin(), R - (R - T) * a.cos()));
    }
    let (dx, dy) = (a_end.cos(), a_end.sin());
    let (bx, by) = *bottom.last().unwrap();
    let (tx, ty) = *top.last().unwrap();
    for k in 1..=6 {
        let s = FLANGE * k as f64 / 6.0;
        bottom.push((bx + s * dx, by + s * dy));
        top.push((tx + s * dx, ty + s * dy));
    }
    (bottom, top)
}

/// The OBJ text and the triangles (vertex indices) of the closed bracket.
fn make_bracket() -> (String, Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let (bottom, top) = profile();
    let n = bottom.len();
    // Vertex (curve c ∈ {bottom, top}, side s ∈ {z0, z1}, i) at index (2c + s)·n + i.
    let mut verts = Vec::with_capacity(4 * n);
    for curve in [&bottom, &top] {
        for z in [Z0, Z1] {
            verts.extend(curve.iter().map(|&(x, y)| Vector3::new(x, y, z)));
        }
    }
    let id = |c: usize, s: usize, i: usize| (2 * c + s) * n + i;
    let mut faces = Vec::new();
    let mut quad = |a: usize, b: usize, c: usize, d: usize| {
        faces.push([a, b, c]);
        faces.push([a, c, d]);
    };
    for i in 0..n - 1 {
        quad(id(1, 0, i), id(1, 1, i), id(1, 1, i + 1), id(1, 0, i + 1)); // top (faces +y)
        quad(id(0, 0, i), id(0, 0, i + 1), id(0, 1, i + 1), id(0, 1, i)); // bottom
        quad(id(0, 0, i), id(1, 0, i), id(1, 0, i + 1), id(0, 0, i + 1)); // side z0
        quad(id(0, 1, i), id(0, 1, i + 1), id(1, 1, i + 1), id(1, 1, i)); // side z1
    }
    quad(id(0, 0, 0), id(0, 1, 0), id(1, 1, 0), id(1, 0, 0)); // start cap
    let e = n - 1;
    quad(id(0, 0, e), id(1, 0, e), id(1, 1, e), id(0, 1, e)); // end cap
    let mut obj = String::from(
        "# teachless bracket: 2 mm sheet, flat region, 60 deg bend of 60 mm radius, flange\n\
         # units: m; frame: PF (the fixture frame); made by tests/cad_bracket.rs\n",
    );
    for v in &verts {
        obj += &format!("v {:.6} {:.6} {:.6}\n", v.x, v.y, v.z);
    }
    for f in &faces {
        obj += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    (obj, verts, faces)
}

fn make_path() -> String {
    let (_, top) = profile();
    let a_end = BEND_DEG.to_radians();
    let p = |(x, y): (f64, f64)| format!("[{x:.6}, {y:.6}, {Z_PATH:.6}]");
    let bend_start = (X1, T);
    let bend_end = (X1 + (R - T) * a_end.sin(), R - (R - T) * a_end.cos());
    let flange_end = *top.last().unwrap();
    let (dx, dy) = (a_end.cos(), a_end.sin());
    let flange_stop = (flange_end.0 - 0.005 * dx, flange_end.1 - 0.005 * dy);
    format!(
        "# The glue bead on the bracket's top surface, in PF (m): points on the surface; the\n\
         # tool keeps `standoff_m` above it along the normal. Made by tests/cad_bracket.rs.\n\
         unit = \"m\"\n\
         part = \"bracket.obj\"\n\
         bead_spacing_m = 0.014\n\
         standoff_m = 0.003\n\
         # The tool leans 30 deg across the bead (towards +z of PF, the cameras' side): the\n\
         # LED stays in view and the wrist keeps clear of its singularity on the bend.\n\
         tilt_deg = 30.0\n\n\
         [[segments]]\nkind = \"line\"\nfrom_pf_m = {}\nto_pf_m = {}\n\n\
         [[segments]]\nkind = \"arc\"\ncentre_pf_m = {}\nfrom_pf_m = {}\nto_pf_m = {}\n\n\
         [[segments]]\nkind = \"line\"\nfrom_pf_m = {}\nto_pf_m = {}\n",
        p((X0 + 0.01, T)),
        p(bend_start),
        p((X1, R)),
        p(bend_start),
        p(bend_end),
        p(bend_end),
        p(flange_stop),
    )
}

#[test]
fn shipped_part_is_what_the_generator_makes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cad");
    let files = [
        ("bracket.obj", make_bracket().0),
        ("bracket.path.toml", make_path()),
    ];
    let files: Vec<(String, String)> = files.into_iter().map(|(n, t)| (n.to_string(), t)).collect();
    common::check_shipped(&dir, &files);
}

#[test]
fn the_bracket_is_a_closed_manifold_with_a_flat_and_a_curved_region() {
    let (_, verts, faces) = make_bracket();
    // Every edge is shared by exactly two triangles, once in each direction (closed, oriented).
    let mut edges: HashMap<(usize, usize), i32> = HashMap::new();
    for f in &faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
        }
    }
    assert!(
        edges.values().all(|&v| v == 0),
        "open or inconsistently oriented edges"
    );
    // Volume by the divergence theorem: thickness × width × profile length.
    let vol: f64 = faces
        .iter()
        .map(|f| verts[f[0]].dot(&verts[f[1]].cross(&verts[f[2]])) / 6.0)
        .sum();
    let length = (X1 - X0) + (R - T / 2.0) * BEND_DEG.to_radians() + FLANGE;
    let want = T * (Z1 - Z0) * length;
    assert!((vol - want).abs() < 0.01 * want, "volume {vol} vs {want}");
    // The top surface is flat (y = T) over x ∈ [X0, X1] and curves beyond.
    let (_, top) = profile();
    assert!(top
        .iter()
        .filter(|p| p.0 <= X1)
        .all(|p| (p.1 - T).abs() < 1e-12));
    assert!(top.iter().any(|p| p.1 > 0.03), "no curved region");
}

#[test]
fn the_glue_path_lies_on_the_top_surface() {
    let text = make_path();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let segs = v["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 3);
    let pt = |s: &toml::Value, key: &str| {
        let a = s[key].as_array().unwrap();
        Vector3::new(
            a[0].as_float().unwrap(),
            a[1].as_float().unwrap(),
            a[2].as_float().unwrap(),
        )
    };
    // On the top surface: the flat (y = T), the bend (distance R − T from the bend's centre) or
    // the flange (on its plane); and continuous.
    let bend_c = Vector3::new(X1, R, Z_PATH);
    let on_top = |p: &Vector3<f64>| {
        let flat = (p.y - T).abs() < 1e-6 && p.x <= X1 + 1e-9;
        let bend = ((p - bend_c).norm() - (R - T)).abs() < 1e-5;
        let a = BEND_DEG.to_radians();
        let n = Vector3::new(-a.sin(), a.cos(), 0.0);
        let q = Vector3::new(X1 + (R - T) * a.sin(), R - (R - T) * a.cos(), Z_PATH);
        let flange = (p - q).dot(&n).abs() < 1e-5;
        flat || bend || flange
    };
    let mut last: Option<Vector3<f64>> = None;
    for s in segs {
        let (a, b) = (pt(s, "from_pf_m"), pt(s, "to_pf_m"));
        assert!(
            on_top(&a) && on_top(&b),
            "{a:?} or {b:?} is off the top surface"
        );
        if let Some(l) = last {
            assert!((l - a).norm() < 1e-5, "the path jumps from {l:?} to {a:?}");
        }
        last = Some(b);
    }
}
