//! The controller-side RAPID module (robots/abb_irb140/rapid/TeachlessServer.mod), checked
//! without a controller: it is the module `export rapid-server` generates for
//! scenes/abb_cell.toml; rapidchecker (PyPI, an independent RAPID grammar checker) accepts it;
//! its blocks balance, it serves every request code of the protocol with the protocol's error
//! codes and CRC polynomial, every string literal and every reply it can build fits RAPID's 80
//! characters; every motion instruction is reached only through the work zone and speed
//! checks, and every error path answers ER and moves nothing. (RobotStudio would be the real
//! check; nobody here has it. The syntax follows the RAPID reference manual.)

#![cfg(unix)]

use crate::common;

use std::path::Path;

fn module() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/abb_irb140/rapid/TeachlessServer.mod"),
    )
    .unwrap()
}

/// The code without comments and string literals (so keywords in them do not count).
fn code_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| {
            let mut out = String::new();
            let mut in_str = false;
            for c in l.chars() {
                match c {
                    '"' => in_str = !in_str,
                    '!' if !in_str => break,
                    _ if !in_str => out.push(c),
                    _ => {}
                }
            }
            out
        })
        .collect()
}

#[test]
fn blocks_balance() {
    let text = module();
    let lines = code_lines(&text);
    let words: Vec<&str> = lines.iter().flat_map(|l| l.split_whitespace()).collect();
    let count = |w: &str| {
        words
            .iter()
            .filter(|x| x.trim_end_matches(';') == w)
            .count()
    };
    assert_eq!(count("MODULE"), 1);
    assert_eq!(count("ENDMODULE"), 1);
    for (open, close) in [
        ("PROC", "ENDPROC"),
        ("FUNC", "ENDFUNC"),
        ("WHILE", "ENDWHILE"),
        ("FOR", "ENDFOR"),
        ("TEST", "ENDTEST"),
    ] {
        assert_eq!(count(open), count(close), "{open}/{close}");
    }
    // IF ... THEN opens a block; the one-line `IF cond statement;` form does not.
    let block_ifs = lines
        .iter()
        .filter(|l| l.trim_start().starts_with("IF ") && l.trim_end().ends_with("THEN"))
        .count();
    assert_eq!(block_ifs, count("ENDIF"), "IF ... THEN / ENDIF");
    // Every statement line ends with `;` or opens/closes a block.
    for l in &lines {
        let t = l.trim();
        if t.is_empty() {
            continue;
        }
        let opener = [
            "IF ", "ELSEIF ", "WHILE ", "FOR ", "TEST ", "PROC ", "FUNC ", "MODULE ",
        ]
        .iter()
        .any(|k| t.starts_with(k));
        let bare = [
            "ELSE",
            "ERROR",
            "ENDIF",
            "ENDWHILE",
            "ENDFOR",
            "ENDTEST",
            "ENDPROC",
            "ENDFUNC",
            "ENDMODULE",
        ]
        .contains(&t);
        let case = t.starts_with("CASE ") || t == "DEFAULT:";
        let continued =
            t.starts_with("AND ") || t.ends_with(" AND") || t.starts_with("RETURN p.trans");
        assert!(
            t.ends_with(';') || opener || bare || case || continued,
            "`{t}`"
        );
    }
}

#[test]
fn it_serves_every_request_with_the_protocols_codes() {
    let text = module();
    for code in [
        "PI", "ST", "SS", "TL", "SP", "ZN", "ML", "MJ", "GP", "GJ", "BC", "BL", "BV", "BE", "BR",
    ] {
        assert!(text.contains(&format!("\"{code}\"")), "no case for {code}");
    }
    for reply in ["OK", "AK", "DN", "?? NK"] {
        assert!(text.contains(reply), "{reply}");
    }
    // Error codes as in src/hardware/message.rs.
    for (name, n) in [
        ("ER_BAD_COMMAND", 1),
        ("ER_WORK_ZONE", 2),
        ("ER_SPEED_CAP", 3),
        ("ER_UNREACHABLE", 4),
        ("ER_MOVE_FAILED", 5),
        ("ER_BUFFER_FULL", 6),
    ] {
        assert!(
            text.contains(&format!("CONST num {name} := {n};")),
            "{name}"
        );
    }
    // CRC-32's reflected polynomial 0xEDB88320, and the line limit.
    assert!(text.contains(&format!("CRC_POLY := {};", 0xEDB8_8320u32)));
    assert!(text.contains("CONST num MAX_LINE := 80;"));
    // The idempotent retry: a repeated sequence and body is answered from the cache.
    assert!(text.contains("reqSeq = lastSeq AND body = lastBody"));
    // Its own work zone and speed caps, checked before moving.
    for k in [
        "ZONE_MIN_X",
        "ZONE_MAX_Z",
        "MAX_TCP_SPEED",
        "MAX_JOINT_FRACTION",
        "InZone(p)",
    ] {
        assert!(text.contains(k), "{k}");
    }
    assert!(text.contains("MoveL") && text.contains("MoveC") && text.contains("MoveAbsJ"));
}

#[test]
fn every_string_and_reply_fits_80_characters() {
    let text = module();
    for l in text.lines() {
        for (k, s) in l.split('"').enumerate() {
            if k % 2 == 1 {
                assert!(s.len() <= 80, "literal of {} chars: {s}", s.len());
            }
        }
    }
    // The replies it builds: `Send` frames a body as the protocol does ("$", "*", eight hex
    // digits, newline), and the longest bodies are GJ's six joints (DnumToStr of 1e-5° counts,
    // ±400° at most) and GP's seven pose values: their lines, encoded by our own encoder,
    // must fit.
    assert!(text.contains(r#"WriteStrBin channel, "$" + body + "*" + Hex8(Crc32(body)) + "\0A";"#));
    let case = |code: &str| {
        let start = text.find(&format!("CASE \"{code}\":")).unwrap();
        let rest = &text[start + 5..];
        rest[..rest.find("CASE ").unwrap()].to_string()
    };
    let gj = case("GJ");
    assert_eq!(gj.matches("DnumToStr(").count(), 6);
    assert_eq!(gj.matches("* 100000, 0)").count(), 6);
    let gp = case("GP");
    assert_eq!(gp.matches("NumToStr(Round(").count(), 7);
    use teachless::hardware::message::{encode_reply, Reply, MAX_LINE};
    let joints = encode_reply(Some(99), &Reply::Ok(vec![-40_000_000; 6])).unwrap();
    let pose = encode_reply(
        Some(99),
        &Reply::Ok(vec![
            -9_999_999, -9_999_999, -9_999_999, 1_000_000, -1_000_000, -1_000_000, -1_000_000,
        ]),
    )
    .unwrap();
    for line in [joints, pose] {
        assert!(line.trim_end().len() <= MAX_LINE, "{line}");
    }
    assert!(text.contains("StrLen(acc) >= MAX_LINE - 1"));
}

/// The code without comments (string literals kept).
fn without_comments(text: &str) -> String {
    text.lines()
        .map(|l| {
            let mut in_str = false;
            let mut end = l.len();
            for (i, c) in l.char_indices() {
                match c {
                    '"' => in_str = !in_str,
                    '!' if !in_str => {
                        end = i;
                        break;
                    }
                    _ => {}
                }
            }
            l[..end].trim_end().to_string()
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The body of routine `name` (from its PROC or FUNC line to its ENDPROC or ENDFUNC).
fn routine(text: &str, name: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .position(|l| {
            let t = l.trim_start();
            (t.starts_with("PROC ") || t.starts_with("FUNC ")) && t.contains(&format!(" {name}("))
        })
        .unwrap_or_else(|| panic!("no routine {name}"));
    let end = start
        + lines[start..]
            .iter()
            .position(|l| matches!(l.trim(), "ENDPROC" | "ENDFUNC"))
            .unwrap();
    lines[start..=end].join("\n")
}

#[test]
fn the_module_is_the_one_generated_for_the_cells_limits() {
    // The committed module is `teachless export rapid-server --cell scenes/abb_cell.toml`:
    // its limits are the cell file's [safety], the PC's own.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cell = teachless::hardware::CellFile::load(&root.join("scenes/abb_cell.toml")).unwrap();
    let safety = cell.require_safety().unwrap();
    let design = teachless::design::CellDesign::load(&cell.design).unwrap();
    let arm = teachless::robot::OpwArm::new(
        teachless::robot::SerialChain::from_urdf_file(&design.resolve(&design.robot.urdf)).unwrap(),
    )
    .unwrap();
    let load = teachless::export::tool_load(&arm).unwrap();
    let generated =
        teachless::export::rapid_server_module(safety, "scenes/abb_cell.toml", &load).unwrap();
    assert!(
        generated == module(),
        "robots/abb_irb140/rapid/TeachlessServer.mod is not the generated module: run \
         `teachless export rapid-server --cell scenes/abb_cell.toml --out \
         robots/abb_irb140/rapid/TeachlessServer.mod`"
    );
    let text = module();
    for (name, v) in [
        ("ZONE_MIN_X", safety.work_zone_min_mm[0]),
        ("ZONE_MIN_Y", safety.work_zone_min_mm[1]),
        ("ZONE_MIN_Z", safety.work_zone_min_mm[2]),
        ("ZONE_MAX_X", safety.work_zone_max_mm[0]),
        ("ZONE_MAX_Y", safety.work_zone_max_mm[1]),
        ("ZONE_MAX_Z", safety.work_zone_max_mm[2]),
        ("MAX_TCP_SPEED", safety.max_tcp_speed_mm_s),
        ("MAX_JOINT_FRACTION", safety.max_joint_speed_fraction),
    ] {
        assert!(
            text.contains(&format!("CONST num {name} := {v};")),
            "{name}"
        );
    }
}

#[test]
fn every_motion_is_reached_only_through_the_zone_and_speed_checks() {
    let text = module();
    let code = without_comments(&text);
    // Motion instructions are in Move alone ...
    let motions = [
        "MoveL ",
        "MoveC ",
        "MoveJ ",
        "MoveAbsJ ",
        "MoveLDO",
        "SearchL",
        "TriggL",
    ];
    let mv = routine(&code, "Move");
    for m in motions {
        assert_eq!(
            code.matches(m).count(),
            mv.matches(m).count(),
            "{m} outside Move"
        );
    }
    // ... which Serve calls only for a request Execute passed ("" from it), and nothing else
    // calls.
    assert_eq!(code.lines().filter(|l| l.trim() == "Move;").count(), 1);
    let serve = routine(&code, "Serve");
    let at = |s: &str, what: &str| s.find(what).unwrap_or_else(|| panic!("no {what}"));
    assert!(at(&serve, "reply := Execute();") < at(&serve, "IF reply = \"\" THEN"));
    assert!(at(&serve, "IF reply = \"\" THEN") < at(&serve, "Move;"));
    // In Execute, each motion's "" follows its work-zone check in its own case (a joint move's
    // end pose by CalcRobT); BR runs only the buffer, which BufferPose fills with checked poses.
    let exec = routine(&code, "Execute");
    let case = |c: &str| {
        let start = exec.find(&format!("CASE \"{c}\":")).unwrap();
        let rest = &exec[start + 5..];
        let end = rest
            .find("CASE ")
            .or_else(|| rest.find("DEFAULT:"))
            .unwrap();
        rest[..end].to_string()
    };
    for c in ["ML", "MJ"] {
        let body = case(c);
        let check = at(&body, "IF NOT InZone(p) RETURN ErrorReply(ER_WORK_ZONE);");
        assert!(check < at(&body, "RETURN \"\";"), "{c}");
    }
    assert!(case("MJ").find("CalcRobT(j, tTeach").unwrap() < case("MJ").find("InZone(p)").unwrap());
    assert_eq!(exec.matches("RETURN \"\";").count(), 3, "ML, MJ, BR only");
    let buffer = routine(&code, "BufferPose");
    let check = at(&buffer, "IF NOT InZone(p) RETURN ErrorReply(ER_WORK_ZONE);");
    for write in ["pendingVia := p;", "bufTo{nBuf} := p;"] {
        assert!(buffer.find(write).unwrap() > check, "{write}");
    }
    // The buffer is written nowhere else.
    for write in ["bufTo{nBuf} :=", "bufVia{nBuf} :=", "pendingVia :="] {
        assert_eq!(
            code.matches(write).count(),
            buffer.matches(write).count(),
            "{write}"
        );
    }
    // The speeds: the TCP speed and joint fraction change only in SP, after its cap check;
    // VelSet always caps the TCP at MAX_TCP_SPEED (joint moves too, whose vmax it overrides),
    // and main sets it before serving anything.
    let sp = case("SP");
    let cap = at(&sp, "RETURN ErrorReply(ER_SPEED_CAP);");
    for set in ["vTeach.v_tcp :=", "jointFraction :="] {
        let assignments = code
            .lines()
            .filter(|l| l.contains(set) && !l.trim_start().starts_with("VAR "))
            .count();
        assert_eq!(assignments, 1, "{set} outside SP");
        assert!(at(&sp, set) > cap, "{set} before the cap check");
    }
    let velsets: Vec<&str> = code.lines().filter(|l| l.contains("VelSet ")).collect();
    assert!(velsets.len() >= 3, "{velsets:?}");
    assert!(
        velsets
            .iter()
            .all(|l| l.trim_end().ends_with(", MAX_TCP_SPEED;")),
        "{velsets:?}"
    );
    assert!(at(&routine(&code, "main"), "VelSet 100, MAX_TCP_SPEED;") < at(&code, "Serve line;"));
    assert!(at(&mv, "VelSet jointFraction * 100, MAX_TCP_SPEED;") < at(&mv, "MoveAbsJ "));
    // Every motion uses the checked speed (vTeach) or, for MoveAbsJ, vmax under VelSet.
    for l in mv.lines().filter(|l| motions.iter().any(|m| l.contains(m))) {
        assert!(
            l.contains(", vTeach,") || (l.contains("MoveAbsJ ") && l.contains(", vmax,")),
            "{l}"
        );
    }
}

#[test]
fn every_error_path_answers_er_and_moves_nothing() {
    let text = module();
    let code = without_comments(&text);
    // No handler resumes after the error (TRYNEXT resumed a half-made request with a
    // zero pose); the one RETRY is main's, after the channel is opened again.
    assert!(!code.contains("TRYNEXT"));
    assert_eq!(code.matches("RETRY;").count(), 1);
    assert!(routine(&code, "main").contains("RETRY;"));
    // Error handlers: main's (the channel) and Serve's, nowhere else (a handler in Execute
    // or PoseArg would answer for a request that Serve then went on with).
    assert_eq!(code.lines().filter(|l| l.trim() == "ERROR").count(), 2);
    let serve = routine(&code, "Serve");
    let handler = &serve[serve
        .find("\nERROR")
        .or_else(|| serve.find("  ERROR"))
        .unwrap()..];
    // It passes a channel failure on to main, stops and clears a motion under way, and
    // answers ER on every other path, then returns: no motion instruction in it.
    assert!(handler.contains("IF sending THEN") && handler.contains("RAISE;"));
    for stop in ["StopMove;", "ClearPath;"] {
        assert!(handler.contains(stop), "{stop}");
    }
    for reply in [
        "reply := ErrorReply(ER_UNREACHABLE);",
        "reply := ErrorReply(ER_MOVE_FAILED);",
        "reply := ErrorReply(ER_BAD_COMMAND);",
    ] {
        assert!(handler.contains(reply), "{reply}");
    }
    assert!(handler.contains("Answer body, reply;") && handler.trim_end().ends_with("ENDPROC"));
    assert!(
        ["MoveL ", "MoveC ", "MoveJ ", "MoveAbsJ "]
            .iter()
            .all(|m| !handler.contains(m))
            && !handler.lines().any(|l| l.trim() == "Move;"),
        "a motion in the error handler"
    );
    // `moving` is set only once the AK has gone and cleared before DN, so an error before
    // the motion (in PoseArg, NOrient, CalcRobT) is a bad command, one during it a failed move.
    let body = &serve[..serve.len() - handler.len()];
    let ak = body.find("Send Reply(\"AK\");").unwrap();
    let on = body.find("moving := TRUE;").unwrap();
    let mv = body.find("\n      Move;").unwrap();
    assert!(ak < on && on < mv);
}

/// rapidchecker on both RAPID files the project writes: the server module and a taught
/// program's module. It is PyPI's `rapidchecker` (0.1.5; `.ci/run` installs it), run as
/// `python3 -m rapidchecker` with Debian's Python (`common::PYTHON`, as the other tools' tests),
/// with its default style rules (two-space indentation).
#[test]
fn rapidchecker_accepts_the_server_and_an_exported_program() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let probe = std::process::Command::new(common::PYTHON)
        .args(["-c", "import rapidchecker"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        assert!(
            std::env::var_os("CI").is_none(),
            "rapidchecker (PyPI) is missing; .ci/run installs it"
        );
        eprintln!("note: rapidchecker (pip install rapidchecker) is missing; skipping");
        return;
    }
    let dir = std::env::temp_dir().join(format!("teachless_rapidchecker_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A taught program's module: the one an analytic rehearsal writes (program/program.mod).
    let out = dir.join("rehearsal");
    let options = teachless::study::RehearsalOptions {
        seed: Some(5),
        sensor: teachless::sim::SensorMode::Analytic,
        out: Some(out.clone()),
        ..teachless::study::RehearsalOptions::new(root.join("scenes/glue_cell.toml"))
    };
    teachless::study::rehearse(&options, Box::new(|_: &str| {})).unwrap();
    let files = [
        root.join("robots/abb_irb140/rapid/TeachlessServer.mod"),
        out.join("program/program.mod"),
    ];
    // Run where no rapidchecker.toml changes its rules.
    let out = std::process::Command::new(common::PYTHON)
        .arg("-m")
        .arg("rapidchecker")
        .args(&files)
        .current_dir(&dir)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "rapidchecker: {said}");
    assert!(said.contains("No RAPID format errors found"), "{said}");
    // And it is not a checker that accepts anything: a statement without its semicolon.
    let bad = dir.join("Bad.mod");
    std::fs::write(
        &bad,
        "MODULE Bad\n  PROC main()\n    TPWrite \"x\"\n  ENDPROC\nENDMODULE\n",
    )
    .unwrap();
    let out = std::process::Command::new(common::PYTHON)
        .args(["-m", "rapidchecker"])
        .arg(&bad)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        !out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_rapid_server_writes_the_module_and_refuses_a_cell_without_limits() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("teachless_rapid_server_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = || std::process::Command::new(env!("CARGO_BIN_EXE_teachless"));
    let out = dir.join("TeachlessServer.mod");
    let o = bin()
        .current_dir(root)
        .args([
            "export",
            "rapid-server",
            "--cell",
            "scenes/abb_cell.toml",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_to_string(&out).unwrap() == module());
    // A cell file without [safety]: refused, naming the file and the section; nothing written.
    let text = std::fs::read_to_string(root.join("scenes/abb_cell.toml")).unwrap();
    let mut kept = Vec::new();
    let mut in_safety = false;
    for l in text.lines() {
        if l.starts_with('[') {
            in_safety = l.trim() == "[safety]";
        }
        if !in_safety {
            kept.push(l);
        }
    }
    let cell = dir.join("no_limits.toml");
    std::fs::write(&cell, kept.join("\n")).unwrap();
    let refused = dir.join("refused.mod");
    let o = bin()
        .args(["export", "rapid-server", "--cell"])
        .arg(&cell)
        .arg("--out")
        .arg(&refused)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("[safety]") && err.contains("no_limits.toml"),
        "{err}"
    );
    assert!(!refused.exists());
    // Without --cell: says what it needs.
    let o = bin()
        .args(["export", "rapid-server", "--out"])
        .arg(&refused)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--cell"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
