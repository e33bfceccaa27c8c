//! Layering, read from the source: which of the crate's top-level modules each layer names.
//! The engine never names the twin, the studies, the hardware or the command line (so it
//! cannot read ground truth); the hardware backend and the cell's design never name the twin
//! (a live cell never loads a TRUE value).
//!
//! Every path into the crate is found, not only `use` lines with a fixed spelling: after
//! comments and string literals are removed, each `crate::…` and `super::…` path — in a `use`
//! tree (`use crate::{sim::X, …}`, nested or over several lines) or written out in the code —
//! is resolved against the file's own module to the top-level module it reaches.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The source without comments, string and character literals (each replaced by a space).
fn strip(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && !prev_is_ident(&b, i) {
            // A raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == '"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            i = j;
            out.push(' ');
        } else if c == '"' {
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push(' ');
        } else if c == '\'' && b.get(i + 2) == Some(&'\'') {
            // 'x'
            i += 3;
            out.push(' ');
        } else if c == '\'' && next == Some('\\') {
            // '\n', '\u{..}'
            i += 2;
            while i < b.len() && b[i] != '\'' {
                i += 1;
            }
            i += 1;
            out.push(' ');
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn prev_is_ident(b: &[char], i: usize) -> bool {
    i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_')
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    PathSep,
    Open,
    Close,
    Comma,
    Other,
}

fn tokens(text: &str) -> Vec<Tok> {
    let b: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(Tok::Ident(b[start..i].iter().collect()));
            continue;
        }
        if c == ':' && b.get(i + 1) == Some(&':') {
            out.push(Tok::PathSep);
            i += 2;
            continue;
        }
        match c {
            '{' => out.push(Tok::Open),
            '}' => out.push(Tok::Close),
            ',' => out.push(Tok::Comma),
            c if c.is_whitespace() => {}
            _ => out.push(Tok::Other),
        }
        i += 1;
    }
    out
}

/// The module path of a source file below `src/` (`src/engine/teach.rs` → `[engine, teach]`,
/// `src/engine/mod.rs` → `[engine]`).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts
        .last()
        .is_some_and(|p| p == "mod" || p == "lib" || p == "main")
    {
        parts.pop();
    }
    parts
}

/// The crate's top-level modules a file's paths reach (`sim`, `engine`, …).
fn top_modules_named(src: &Path, file: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(file).unwrap();
    let toks = tokens(&strip(&text));
    let here = module_of(src, file);
    let mut found = BTreeSet::new();
    let mut i = 0;
    while i < toks.len() {
        // A path starts at `crate` or at a run of `super`s, not after another `::`.
        let starts = matches!(&toks[i], Tok::Ident(w) if w == "crate" || w == "super")
            && !(i > 0 && toks[i - 1] == Tok::PathSep);
        if !starts {
            i += 1;
            continue;
        }
        let mut base: Vec<String> = here.clone();
        let mut j = i;
        if toks[j] == Tok::Ident("crate".into()) {
            base.clear();
            j += 1;
        } else {
            while toks.get(j) == Some(&Tok::Ident("super".into())) {
                base.pop();
                j += 1;
                if toks.get(j) == Some(&Tok::PathSep)
                    && toks.get(j + 1) == Some(&Tok::Ident("super".into()))
                {
                    j += 1;
                }
            }
        }
        if toks.get(j) != Some(&Tok::PathSep) {
            i = j.max(i + 1);
            continue;
        }
        j += 1;
        collect_tree(&toks, j, &base, &mut found);
        i = j;
    }
    found
}

/// From `toks[at]` (just after a `::`), the top-level modules reached: an identifier, or each
/// item of a `{…}` group.
fn collect_tree(toks: &[Tok], at: usize, base: &[String], found: &mut BTreeSet<String>) {
    let top = |first: &str| -> String {
        if base.is_empty() {
            first.to_string()
        } else {
            base[0].clone()
        }
    };
    match toks.get(at) {
        Some(Tok::Ident(w)) => {
            found.insert(top(w));
        }
        Some(Tok::Open) if base.is_empty() => {
            // Each item at depth one: its first identifier is a top-level module.
            let mut depth = 0;
            let mut expect_item = true;
            for t in &toks[at..] {
                match t {
                    Tok::Open => {
                        depth += 1;
                        if depth == 1 {
                            expect_item = true;
                        }
                    }
                    Tok::Close => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    Tok::Comma if depth == 1 => expect_item = true,
                    Tok::Ident(w) if depth == 1 && expect_item => {
                        found.insert(w.clone());
                        expect_item = false;
                    }
                    _ => {}
                }
            }
        }
        Some(Tok::Open) => {
            found.insert(base[0].clone());
        }
        _ => {}
    }
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if dir.is_file() {
        return vec![dir.to_path_buf()];
    }
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every file of `layer` (a folder or file below `src/`) names none of `forbidden`.
fn assert_layer_avoids(layer: &str, forbidden: &[&str]) {
    let src = src();
    let files = rust_files(&src.join(layer));
    assert!(!files.is_empty(), "no source under src/{layer}");
    for f in files {
        let named = top_modules_named(&src, &f);
        for bad in forbidden {
            assert!(
                !named.contains(*bad),
                "{} names crate::{bad} (it names {:?})",
                f.display(),
                named
            );
        }
    }
}

#[test]
fn the_engine_names_nothing_of_the_twin_the_studies_the_hardware_or_the_command_line() {
    assert_layer_avoids(
        "engine",
        &["sim", "study", "hardware", "cli", "design", "export"],
    );
}

#[test]
fn the_hardware_backend_knows_nothing_of_the_twin() {
    assert_layer_avoids("hardware", &["sim", "study", "cli"]);
}

#[test]
fn the_cells_design_knows_nothing_of_the_twin() {
    assert_layer_avoids("design.rs", &["sim", "study", "hardware", "cli"]);
}

/// The reader itself: each way of naming a module is found, and comments and strings are not.
#[test]
fn the_path_reader_finds_every_spelling_and_ignores_comments_and_strings() {
    let dir = std::env::temp_dir().join(format!("teachless-layering-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("engine")).unwrap();
    let cases = [
        ("use crate::sim::TwinWorld;", vec!["sim"]),
        (
            "use crate::{camera::Cahvor, sim::{Scene, TwinWorld}};",
            vec!["camera", "sim"],
        ),
        (
            "use crate::{\n    hardware,\n    study::rehearse,\n};",
            vec!["hardware", "study"],
        ),
        ("fn f() { let t = crate::sim::lock_twin(x); }", vec!["sim"]),
        ("use super::super::sim::Scene;", vec!["sim"]),
        ("use super::cell::Cell;", vec!["engine"]),
        (
            "// use crate::sim::X;\n/* crate::study */ let s = \"crate::hardware\";",
            vec![],
        ),
        (
            "let s = r#\"crate::sim\"#; use crate::robot::Joints;",
            vec!["robot"],
        ),
    ];
    for (code, want) in cases {
        let f = src.join("engine/teach.rs");
        std::fs::write(&f, code).unwrap();
        let got = top_modules_named(&src, &f);
        let want: BTreeSet<String> = want.into_iter().map(String::from).collect();
        assert_eq!(got, want, "for {code:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
