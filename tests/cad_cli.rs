//! `teachless targets` and `teachless export` on the shipped part and a rehearsed program:
//! what they write, and their errors.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_teachless"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("teachless-cadcli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn targets_writes_the_bead_and_names_its_pieces() {
    let out = tmp("targets.json");
    let o = bin()
        .args(["targets", "--path", "cad/bracket.path.toml", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("2 lines and 1 arcs") && text.contains("radius 55.00 mm"),
        "{text}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let targets = v["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 15);
    assert_eq!(targets[6]["motion"], "arc_via");
    assert_eq!(targets[7]["motion"], "arc_end");
    // The scene-less run skips the reach check; a missing file is named.
    let o = bin()
        .args([
            "targets",
            "--path",
            "cad/nope.path.toml",
            "--scene",
            "none",
            "--out",
        ])
        .arg(tmp("x.json"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.path.toml"));
}

#[test]
fn export_writes_rapid_csv_and_json_from_a_program() {
    let dir = tmp("rehearsal");
    let o = bin()
        .args(["rehearse", "--sensor", "analytic", "--seed", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let program = dir.join("program/program.json");
    for (format, file, needle) in [
        ("rapid", "p.mod", "MODULE Cell7"),
        ("csv", "p.csv", "id,motion,x_bf_mm"),
        ("json", "p.json", "\"joints_deg\""),
    ] {
        let out = tmp(file);
        let mut c = bin();
        c.args(["export", format, "--program"])
            .arg(&program)
            .arg("--out")
            .arg(&out);
        if format == "rapid" {
            c.args(["--module", "Cell7"]);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            std::fs::read_to_string(&out).unwrap().contains(needle),
            "{format}"
        );
    }
    // The rapid module written by `export` is the one `rehearse` wrote (same name aside).
    let a = std::fs::read_to_string(dir.join("program/program.mod")).unwrap();
    let b = std::fs::read_to_string(tmp("p.mod")).unwrap();
    assert_eq!(a.replace("TeachlessGlue", "Cell7"), b);
    // A damaged program is named.
    let bad = tmp("bad.json");
    std::fs::write(&bad, "{\"version\": 1,").unwrap();
    let o = bin()
        .args(["export", "rapid", "--program"])
        .arg(&bad)
        .arg("--out")
        .arg(tmp("bad.mod"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.json"));
    assert!(!tmp("bad.mod").exists());
}
