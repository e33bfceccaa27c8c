//! The scene file as a TOML document before it becomes a [`super::Scene`]: merged over the
//! design it names (tables key by key, `[[cameras]]` entry by entry, a value given twice an
//! error), and with the numbers a study sweeps replaced by their dotted keys.

use std::path::{Path, PathBuf};

use crate::design::CellDesign;
use crate::engine::TeachConfig;
use crate::error::{parse_toml, read_text, Error, Result};

/// The scene document `scene` (read from `scene_path`) merged over its design file `rel`
/// (relative to the scene): tables key by key, arrays of tables entry by entry; a value given
/// in both, unless the same, is an error naming it. The design's paths are rewritten relative to the scene.
pub(super) fn merged_with_design(
    scene_path: &Path,
    rel: &Path,
    scene: toml::Value,
) -> Result<toml::Value> {
    let design_path = scene_path.parent().unwrap_or(Path::new(".")).join(rel);
    // Loaded as a design first: its own errors name its file and line, and a TRUE key in it
    // is refused there.
    CellDesign::load(&design_path)?;
    let text = read_text(&design_path)?;
    let mut doc: toml::Value = parse_toml(&text, &design_path)?;
    rebase_paths(&mut doc, rel.parent().unwrap_or(Path::new("")));
    merge_into(&mut doc, scene, "", &design_path, scene_path)?;
    Ok(doc)
}

/// The keys of a scene document that hold paths, relative to the file that gives them.
const PATH_KEYS: [&[&str]; 5] = [
    &["design"],
    &["robot", "urdf"],
    &["robot", "errors"],
    &["part", "mesh"],
    &["part", "glue_path"],
];

/// Rewrites the document's paths ([`PATH_KEYS`]) as seen from a file in the folder
/// `prefix` is relative to.
fn rebase_paths(doc: &mut toml::Value, prefix: &Path) {
    for key in PATH_KEYS {
        let mut at = Some(&mut *doc);
        for k in key {
            at = at.and_then(|v| v.get_mut(*k));
        }
        if let Some(toml::Value::String(p)) = at {
            *p = prefix.join(&*p).to_string_lossy().into_owned();
        }
    }
}

/// How many scenes deep `extends` may go (a loop is refused there).
const MAX_EXTENDS_DEPTH: usize = 8;

/// The scene document `doc` (read from `path`) with what it builds on: the scene it
/// `extends` (its keys given here replace that scene's, tables key by key; its paths are
/// rewritten relative to this file), or the design it names ([`merged_with_design`]).
pub(super) fn resolved_document(
    path: &Path,
    doc: toml::Value,
    depth: usize,
) -> Result<toml::Value> {
    let err = |message: String| Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        message,
    };
    if let Some(ext) = doc.get("extends") {
        if doc.get("design").is_some() {
            return Err(err(
                "a scene that `extends` another takes its design from it: give `extends` or `design`, not both".into(),
            ));
        }
        let rel = PathBuf::from(
            ext.as_str()
                .ok_or_else(|| err("`extends` must be a path (a string)".into()))?,
        );
        if depth >= MAX_EXTENDS_DEPTH {
            return Err(err(format!(
                "`extends` goes more than {MAX_EXTENDS_DEPTH} scenes deep (a loop?)"
            )));
        }
        let base_path = path.parent().unwrap_or(Path::new(".")).join(&rel);
        let text = read_text(&base_path)?;
        let base_doc: toml::Value = parse_toml(&text, &base_path)?;
        let mut base = resolved_document(&base_path, base_doc, depth + 1)?;
        rebase_paths(&mut base, rel.parent().unwrap_or(Path::new("")));
        let mut over = doc;
        if let Some(t) = over.as_table_mut() {
            t.remove("extends");
        }
        overlay(&mut base, over);
        return Ok(base);
    }
    if let Some(design) = doc.get("design") {
        let rel = PathBuf::from(
            design
                .as_str()
                .ok_or_else(|| err("`design` must be a path (a string)".into()))?,
        );
        return merged_with_design(path, &rel, doc);
    }
    Ok(doc)
}

/// Lays `over` on `base`: tables key by key, any other value (arrays of tables too)
/// replaced whole.
fn overlay(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(existing) => overlay(existing, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// Merges `over` into `base` (see [`merged_with_design`]); `at` is the dotted key so far.
pub(super) fn merge_into(
    base: &mut toml::Value,
    over: toml::Value,
    at: &str,
    design_path: &Path,
    scene_path: &Path,
) -> Result<()> {
    let clash = |message: String| Error::Parse {
        path: scene_path.to_path_buf(),
        line: 0,
        message,
    };
    let key = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    None => {
                        b.insert(k, v);
                    }
                    Some(existing) => merge_into(existing, v, &key(&k), design_path, scene_path)?,
                }
            }
            Ok(())
        }
        (toml::Value::Array(b), toml::Value::Array(o))
            if b.iter().chain(&o).all(toml::Value::is_table) =>
        {
            if b.len() != o.len() {
                return Err(clash(format!(
                    "`{at}` has {} entries here and {} in the design {}: give one per design entry, in its order",
                    o.len(),
                    b.len(),
                    design_path.display()
                )));
            }
            for (k, (be, oe)) in b.iter_mut().zip(o).enumerate() {
                merge_into(be, oe, &key(&k.to_string()), design_path, scene_path)?;
            }
            Ok(())
        }
        // The same value in both (a camera's `name`, to say which entry this is) is fine.
        (b, o) if *b == o => Ok(()),
        _ => Err(clash(format!(
            "`{at}` is given here and in the design {} with another value: the design is the one place for it",
            design_path.display()
        ))),
    }
}

/// Sets each `(dotted key, value)` in `doc` (see [`super::Scene::load_with`]); returns the keys that
/// were not in the document and were added.
pub(super) fn apply_overrides(
    doc: &mut toml::Value,
    overrides: &[(String, f64)],
) -> Result<Vec<Vec<String>>> {
    let mut added: Vec<Vec<String>> = Vec::new();
    for (key, value) in overrides {
        let bad = |message: String| Error::InvalidArgument {
            name: format!("scene key `{key}`"),
            message,
        };
        let parts: Vec<&str> = key.split('.').collect();
        let mut at = &mut *doc;
        for (depth, part) in parts.iter().enumerate() {
            let last = depth + 1 == parts.len();
            at = match at {
                toml::Value::Table(t) => {
                    if !t.contains_key(*part) {
                        let fresh = if last {
                            added.push(parts.iter().map(|p| p.to_string()).collect());
                            toml::Value::Float(*value)
                        } else {
                            toml::Value::Table(Default::default())
                        };
                        t.insert(part.to_string(), fresh);
                    }
                    t.get_mut(*part).expect("present")
                }
                toml::Value::Array(a) => {
                    let i: usize = part
                        .parse()
                        .map_err(|_| bad(format!("`{part}` is not an index")))?;
                    let n = a.len();
                    a.get_mut(i)
                        .ok_or_else(|| bad(format!("index {i} is past the {n} entries")))?
                }
                _ => return Err(bad(format!("`{part}` is inside a value"))),
            };
        }
        *at = match at {
            toml::Value::Integer(_) => toml::Value::Integer(value.round() as i64),
            toml::Value::Float(_) => toml::Value::Float(*value),
            // A switch: 0 is off, 1 on (a study sweeps `sensor.bayer=0..1 --vary-steps 2`).
            toml::Value::Boolean(_) if *value == 0.0 || *value == 1.0 => {
                toml::Value::Boolean(*value == 1.0)
            }
            toml::Value::Boolean(_) => {
                return Err(bad(format!("is a switch: 0 or 1, not {value}")))
            }
            other => return Err(bad(format!("is not a number (it is {})", other.type_str()))),
        };
    }
    Ok(added)
}

/// Fills the document's `[teach]` with the defaults of every key it leaves out, so that a
/// swept key the file does not give (`teach.preplan_grid.0`) has its default's shape to
/// change.
pub(super) fn with_teach_defaults(doc: &mut toml::Value) -> Result<()> {
    let defaults = toml::Value::try_from(TeachConfig::default()).map_err(|e| Error::Output {
        what: "the [teach] defaults".into(),
        message: e.to_string(),
    })?;
    let toml::Value::Table(root) = doc else {
        return Ok(());
    };
    let teach = root
        .entry("teach")
        .or_insert_with(|| toml::Value::Table(Default::default()));
    if let (toml::Value::Table(t), toml::Value::Table(d)) = (teach, defaults) {
        for (k, v) in d {
            t.entry(k).or_insert(v);
        }
    }
    Ok(())
}

/// A digest of the scene file `path` as a study sees it: the document merged over its design,
/// and the bytes of the files they name (the URDF, the arm's error model, the part's mesh and
/// glue path). Two studies' trials can be mixed only if their digests agree; any edit to any
/// of these changes it. 16 hex digits of FNV-1a (64 bit), written here because it is ten
/// lines, stable across Rust releases (std's `DefaultHasher` is not) and only has to tell
/// edits apart, not resist them.
pub(super) fn scene_digest(path: &Path) -> Result<String> {
    let text = read_text(path)?;
    let doc: toml::Value = parse_toml(&text, path)?;
    let mut doc = resolved_document(path, doc, 0)?;
    if let Some(t) = doc.as_table_mut() {
        // Where the design is does not matter, only what it says (merged in above).
        t.remove("design");
    }
    // toml's tables are ordered by key, so the same document renders the same text.
    let mut bytes = doc.to_string().into_bytes();
    let dir = path.parent().unwrap_or(Path::new("."));
    // Every path key but `design` (removed above: its content is in the document).
    for key in PATH_KEYS {
        let mut at = Some(&doc);
        for k in key {
            at = at.and_then(|v| v.get(*k));
        }
        if let Some(p) = at.and_then(toml::Value::as_str) {
            // A file that cannot be read is the scene's error, reported when it loads.
            bytes.extend(std::fs::read(dir.join(p)).unwrap_or_default());
        }
    }
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    Ok(format!("{h:016x}"))
}
