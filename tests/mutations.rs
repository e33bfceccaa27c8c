//! Every parser against thousands of seeded random mutations of a valid file: a clear error or
//! a valid result, never a panic. The files are the shipped ones (the default scene and its
//! design, the live cell file, the IRB 140's URDF, the bracket's mesh and glue path, the
//! example's camera model and CSV) and a program taught by an analytic rehearsal.
//!
//! Mutations are what damaged and hand-edited files do: a byte changed, a span deleted or
//! repeated, a line dropped, doubled or swapped, the file cut short, a number replaced by a
//! hostile one (NaN, ±inf, 1e308, -0, an empty string, a word). Each parser runs inside
//! `catch_unwind`; a panic writes the mutated input to the temporary folder and fails naming it,
//! so that the case can be replayed. The seed is fixed: the same cases every run. (The
//! protocol's lines have their own such test, in tests/hardware_protocol.rs.)

use crate::common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-mutations-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Values a hostile edit puts where a number was.
const HOSTILE: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "",
    "x",
    "1e999",
    "18446744073709551616",
    "-1",
    "0.5",
    "\"",
    "[",
    "]",
    "{",
    ",",
    "=",
];

/// One random mutation of `text` (bytes; may leave it invalid UTF-8).
fn mutate(rng: &mut ChaCha8Rng, text: &[u8]) -> Vec<u8> {
    let mut t = text.to_vec();
    let n = t.len().max(1);
    let lines =
        |t: &[u8]| -> Vec<Vec<u8>> { t.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect() };
    match rng.random_range(0..9) {
        0 => {
            // A byte changed.
            let i = rng.random_range(0..n.min(t.len()).max(1));
            if let Some(b) = t.get_mut(i) {
                *b ^= rng.random_range(1..=255u8);
            }
        }
        1 => {
            // A span deleted.
            let i = rng.random_range(0..n);
            let len = rng.random_range(1..64).min(t.len().saturating_sub(i));
            t.drain(i.min(t.len())..(i + len).min(t.len()));
        }
        2 => {
            // A span repeated.
            let i = rng.random_range(0..n).min(t.len());
            let len = rng.random_range(1..64).min(t.len() - i);
            let span = t[i..i + len].to_vec();
            t.splice(i..i, span);
        }
        3 => {
            // Cut short.
            t.truncate(rng.random_range(0..n));
        }
        4 | 5 => {
            // A number replaced by a hostile value.
            let text = String::from_utf8_lossy(&t).into_owned();
            let starts: Vec<usize> = text
                .char_indices()
                .filter(|(i, c)| {
                    (c.is_ascii_digit() || *c == '-')
                        && !text[..*i]
                            .chars()
                            .next_back()
                            .is_some_and(|p| p.is_ascii_alphanumeric() || p == '.' || p == '_')
                })
                .map(|(i, _)| i)
                .collect();
            if let Some(&s) = starts.get(rng.random_range(0..starts.len().max(1))) {
                let end = text[s..]
                    .find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
                    .map_or(text.len(), |e| s + e);
                let v = HOSTILE[rng.random_range(0..HOSTILE.len())];
                t = format!("{}{v}{}", &text[..s], &text[end..]).into_bytes();
            }
        }
        6 => {
            // A line dropped.
            let mut l = lines(&t);
            if !l.is_empty() {
                let i = rng.random_range(0..l.len());
                l.remove(i);
            }
            t = l.join(&b'\n');
        }
        7 => {
            // A line doubled.
            let mut l = lines(&t);
            if !l.is_empty() {
                let i = rng.random_range(0..l.len());
                let line = l[i].clone();
                l.insert(i, line);
            }
            t = l.join(&b'\n');
        }
        _ => {
            // Two lines swapped.
            let mut l = lines(&t);
            if l.len() > 1 {
                let (i, j) = (rng.random_range(0..l.len()), rng.random_range(0..l.len()));
                l.swap(i, j);
            }
            t = l.join(&b'\n');
        }
    }
    t
}

/// Feeds `cases` mutations of `valid` (one to three at a time) to `parse`, which reads the
/// file at the path it is given. Returns how many parsed and how many were refused.
fn fuzz(
    name: &str,
    valid: &[u8],
    cases: usize,
    seed: u64,
    parse: impl Fn(&Path) -> bool,
) -> (usize, usize) {
    let file = tmp(name);
    std::fs::write(&file, valid).unwrap();
    assert!(parse(&file), "{name}: the valid file does not parse");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..cases {
        let mut t = valid.to_vec();
        for _ in 0..rng.random_range(1..=3) {
            t = mutate(&mut rng, &t);
        }
        std::fs::write(&file, &t).unwrap();
        match catch_unwind(AssertUnwindSafe(|| parse(&file))) {
            Ok(true) => ok += 1,
            Ok(false) => refused += 1,
            Err(_) => {
                let keep = tmp(&format!("panic-{case}-{name}"));
                std::fs::write(&keep, &t).unwrap();
                panic!(
                    "{name}: case {case} panicked; its input is {}",
                    keep.display()
                );
            }
        }
    }
    eprintln!("{name}: {cases} mutations, {ok} parsed, {refused} refused");
    (ok, refused)
}

/// `result` is a clear error (one that names something) or a value.
fn judged<T>(result: teachless::Result<T>) -> bool {
    match result {
        Ok(_) => true,
        Err(e) => {
            let m = e.to_string();
            assert!(m.len() > 10, "an error that says nothing: {m:?}");
            false
        }
    }
}

#[test]
fn csv_tables() {
    let valid = std::fs::read(root().join("scenes/camera_example/left_preplan.csv")).unwrap();
    let (ok, refused) = fuzz("points.csv", &valid, 3000, 1, |p| {
        judged(teachless::table::read_table(
            p,
            5,
            6,
            &["x", "y", "z", "u", "v", "w"],
        ))
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

#[test]
fn cahvor_files() {
    let valid = std::fs::read(root().join("scenes/camera_example/left_true.cahvor")).unwrap();
    let (ok, refused) = fuzz("model.cahvor", &valid, 3000, 2, |p| {
        judged(teachless::camera::CameraModelFile::read(p))
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

/// The default scene, its design beside it by absolute path (so the mutated copy can live in
/// the temporary folder).
#[test]
fn scene_and_design_files() {
    let scenes = root().join("scenes");
    let scene = common::default_scene_text_anywhere();
    let (ok, refused) = fuzz("scene.toml", scene.as_bytes(), 2000, 3, |p| {
        judged(teachless::sim::Scene::load(p))
    });
    assert!(
        ok > 0 && refused > 0,
        "scene: {ok} parsed, {refused} refused"
    );
    let design = std::fs::read_to_string(scenes.join("glue_cell_design.toml"))
        .unwrap()
        .replace("\"../", &format!("\"{}/../", scenes.display()));
    let (ok, refused) = fuzz("design.toml", design.as_bytes(), 2000, 4, |p| {
        judged(teachless::design::CellDesign::load(p))
    });
    assert!(
        ok > 0 && refused > 0,
        "design: {ok} parsed, {refused} refused"
    );
}

#[test]
fn cell_files() {
    let scenes = root().join("scenes");
    let cell = std::fs::read_to_string(scenes.join("abb_cell.toml"))
        .unwrap()
        .replace(
            "design = \"glue_cell_design.toml\"",
            &format!("design = {:?}", scenes.join("glue_cell_design.toml")),
        );
    let (ok, refused) = fuzz("cell.toml", cell.as_bytes(), 2000, 5, |p| {
        judged(teachless::hardware::CellFile::load(p))
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

#[test]
fn urdf_files() {
    let urdf = root().join("robots/abb_irb140/irb140.urdf");
    let valid = std::fs::read(&urdf).unwrap();
    let (ok, refused) = fuzz("arm.urdf", &valid, 2000, 6, |p| {
        // Read beside the real one, so that its mesh paths resolve as they would.
        let text = match std::fs::read_to_string(p) {
            Ok(t) => t,
            Err(_) => return false,
        };
        match teachless::robot::SerialChain::from_urdf_str(&text, &urdf) {
            Ok(chain) => judged(teachless::robot::OpwArm::new(chain)),
            Err(e) => judged::<()>(Err(e)),
        }
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

#[test]
fn glue_path_files() {
    let cad = root().join("cad");
    let path = std::fs::read_to_string(cad.join("bracket.path.toml"))
        .unwrap()
        .replace(
            "part = \"bracket.obj\"",
            &format!("part = {:?}", cad.join("bracket.obj")),
        );
    let (ok, refused) = fuzz("bead.path.toml", path.as_bytes(), 2000, 7, |p| {
        judged(teachless::cad::GluePath::load(p))
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

#[test]
fn mesh_files() {
    use teachless::cad::{LengthUnit, PartMesh};
    let obj = std::fs::read_to_string(root().join("cad/bracket.obj")).unwrap();
    let (ok, refused) = fuzz("part.obj", obj.as_bytes(), 1000, 8, |p| {
        judged(PartMesh::load(p, LengthUnit::Metre))
    });
    assert!(ok > 0 && refused > 0, "obj: {ok} parsed, {refused} refused");
    // The same part as ASCII and binary STL.
    let mut v = Vec::new();
    let mut tris = Vec::new();
    for line in obj.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first() {
            Some(&"v") => v.push([1, 2, 3].map(|i| w[i].parse::<f64>().unwrap())),
            Some(&"f") => tris.push([1, 2, 3].map(|i| w[i].parse::<usize>().unwrap() - 1)),
            _ => {}
        }
    }
    let mut ascii = String::from("solid part\n");
    let mut binary = vec![0u8; 80];
    binary.extend((tris.len() as u32).to_le_bytes());
    for t in &tris {
        ascii += "facet normal 0 0 0\n outer loop\n";
        binary.extend([0u8; 12]);
        for &i in t {
            ascii += &format!("  vertex {} {} {}\n", v[i][0], v[i][1], v[i][2]);
            binary.extend(v[i].iter().flat_map(|x| (*x as f32).to_le_bytes()));
        }
        ascii += " endloop\nendfacet\n";
        binary.extend([0u8; 2]);
    }
    ascii += "endsolid part\n";
    let (ok, refused) = fuzz("part.stl", ascii.as_bytes(), 1000, 9, |p| {
        judged(PartMesh::load(p, LengthUnit::Metre))
    });
    assert!(
        ok > 0 && refused > 0,
        "ascii stl: {ok} parsed, {refused} refused"
    );
    let (ok, refused) = fuzz("part-binary.stl", &binary, 1000, 10, |p| {
        judged(PartMesh::load(p, LengthUnit::Metre))
    });
    assert!(
        ok + refused == 1000,
        "binary stl: {ok} parsed, {refused} refused"
    );
}

#[test]
fn program_files() {
    use teachless::sim::SensorMode;
    use teachless::study::{rehearse, RehearsalOptions};
    let out = tmp("rehearsal");
    let _ = std::fs::remove_dir_all(&out);
    let mut o = RehearsalOptions::new(root().join("scenes/glue_cell.toml"));
    o.sensor = SensorMode::Analytic;
    o.reteach = false;
    o.out = Some(out.clone());
    rehearse(&o, Box::new(|_| {})).unwrap();
    let valid = std::fs::read(out.join("program/program.json")).unwrap();
    let (ok, refused) = fuzz("program.json", &valid, 3000, 11, |p| {
        judged(teachless::engine::TaughtProgram::load(p))
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}
