//! The taught program as an ABB RAPID module (RAPID Reference Manual, Instructions and Data
//! types): a `tooldata` for the tool (its TCP from the controller's model of the tool flange),
//! a `wobjdata` whose user frame is the fixture as detected (PF in BF), one `robtarget` per
//! taught pose in that frame (mm; quaternion `[q1, q2, q3, q4]` with q1 the scalar part;
//! configuration data `[cf1, cf4, cf6, cfx]` from the taught joint solution; external axes
//! `9E9`), and a `main` procedure: `MoveJ` to an approach point above the first pose, `MoveL`
//! / `MoveC` along the bead with the process speed and zone (`fine` where the bead starts and
//! stops), and back out along the tool axis.

use std::fmt::Write as _;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::engine::{path_moves, PathMove, TaughtProgram};
use crate::error::{Error, Result};
use crate::robot::{configuration, OpwArm};

/// What the module needs besides the program.
#[derive(Debug, Clone, PartialEq)]
pub struct RapidOptions {
    /// The module's name (a RAPID identifier).
    pub module_name: String,
    /// Speed along the bead (m/s).
    pub process_speed_m_s: f64,
    /// Zone radius while blending through the bead's points (m); start and end are `fine`.
    pub process_zone_m: f64,
    /// Speed of the approach and retreat (m/s).
    pub approach_speed_m_s: f64,
    /// How far above the first and last pose the approach and retreat are (m, along the
    /// tool axis).
    pub standoff_m: f64,
    /// Run arcs as MoveC (else straight moves to their ends).
    pub circular_moves: bool,
}

impl Default for RapidOptions {
    fn default() -> Self {
        RapidOptions {
            module_name: "TeachlessGlue".into(),
            process_speed_m_s: 0.1,
            process_zone_m: 0.001,
            approach_speed_m_s: 0.2,
            standoff_m: 0.04,
            circular_moves: true,
        }
    }
}

impl RapidOptions {
    /// The speeds, zone, standoff and arcs of the engine's parameters.
    pub fn from_config(config: &crate::engine::TeachConfig) -> Self {
        RapidOptions {
            process_speed_m_s: config.process_speed_m_s,
            approach_speed_m_s: config.approach_speed_m_s.max(0.05),
            standoff_m: config.approach_standoff_m,
            circular_moves: config.circular_moves,
            process_zone_m: config.process_zone_m,
            ..RapidOptions::default()
        }
    }
}

/// Writes `program.mod` (RAPID), `poses.json` and `poses.csv` for `program` into `dir`, each
/// atomically; returns the module's path.
pub fn write_program_exports(
    program: &TaughtProgram,
    arm: &OpwArm,
    options: &RapidOptions,
    dir: &std::path::Path,
) -> Result<std::path::PathBuf> {
    use crate::atomic_file::write_atomic;
    let module = rapid_module(program, arm, options)?;
    let path = dir.join("program.mod");
    write_atomic(&path, module.as_bytes())?;
    let rows = super::poses::pose_rows(program, arm);
    write_atomic(
        &dir.join("poses.json"),
        super::poses::poses_json(&rows).as_bytes(),
    )?;
    write_atomic(
        &dir.join("poses.csv"),
        super::poses::poses_csv(&rows).as_bytes(),
    )?;
    Ok(path)
}

/// The longest string RAPID holds (characters).
pub const RAPID_STRING_MAX: usize = 80;
/// The longest identifier RAPID accepts (characters).
pub const RAPID_IDENTIFIER_MAX: usize = 32;

/// RAPID's reserved words (RAPID kernel manual, "Reserved words": RobotWare 6's list, with
/// RobotWare 8's BREAK and CONTINUE). RAPID is case-insensitive: none may name anything, in
/// any case.
#[rustfmt::skip]
pub const RAPID_RESERVED_WORDS: [&str; 59] = [
    "ALIAS", "AND", "BACKWARD", "BREAK", "CASE", "CONNECT", "CONST", "CONTINUE", "DEFAULT", "DIV",
    "DO", "ELSE", "ELSEIF", "ENDFOR", "ENDFUNC", "ENDIF", "ENDMODULE", "ENDPROC", "ENDRECORD",
    "ENDTEST", "ENDTRAP", "ENDWHILE", "ERROR", "EXIT", "FALSE", "FOR", "FROM", "FUNC", "GOTO",
    "IF", "INOUT", "LOCAL", "MOD", "MODULE", "NOSTEPIN", "NOT", "NOVIEW", "OR", "PERS", "PROC",
    "RAISE", "READONLY", "RECORD", "RETRY", "RETURN", "STEP", "SYSMODULE", "TEST", "THEN", "TO",
    "TRAP", "TRUE", "TRYNEXT", "UNDO", "VAR", "VIEWONLY", "WHILE", "WITH", "XOR",
];

/// Whether `s` is one of [`RAPID_RESERVED_WORDS`], in any case.
pub fn is_rapid_reserved(s: &str) -> bool {
    RAPID_RESERVED_WORDS
        .iter()
        .any(|w| w.eq_ignore_ascii_case(s))
}

/// The names the module declares besides one robtarget per target: a target's name must
/// differ from each of them in any case.
const FIXED_NAMES: [&str; 8] = [
    "tGlue",
    "wFixture",
    "vBead",
    "vApproach",
    "zBead",
    "pApproach",
    "pRetreat",
    "main",
];

/// A RAPID identifier for `id`: letters, digits and `_`, starting with a letter, at most 32
/// characters, prefixed `p`.
pub fn robtarget_name(id: &str) -> String {
    let mut s: String = id
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    s.insert(0, 'p');
    s.truncate(RAPID_IDENTIFIER_MAX);
    s
}

/// `[x,y,z]` in mm with 0.1 µm resolution.
fn pos_mm(v: &Vector3<f64>) -> String {
    format!("[{:.4},{:.4},{:.4}]", v.x * 1e3, v.y * 1e3, v.z * 1e3)
}

/// `[q1,q2,q3,q4]`, q1 the scalar part, q1 ≥ 0, 9 decimals (a rotation to ~1e-9 rad).
fn quat(q: &UnitQuaternion<f64>) -> String {
    let mut c = q.into_inner().coords; // (i, j, k, w)
    if c.w < 0.0 {
        c = -c;
    }
    format!("[{:.9},{:.9},{:.9},{:.9}]", c.w, c.x, c.y, c.z)
}

/// `pose` as RAPID's `pose` data: `[trans, rot]`.
fn pose_data(p: &Isometry3<f64>) -> String {
    format!("[{},{}]", pos_mm(&p.translation.vector), quat(&p.rotation))
}

fn speed(name: &str, v_m_s: f64) -> String {
    // speeddata: [v_tcp mm/s, v_ori deg/s, v_leax mm/s, v_reax deg/s].
    format!(
        "CONST speeddata {name}:=[{:.1},500,5000,1000];",
        v_m_s * 1e3
    )
}

/// The module text for `program` on `arm` (the controller's model: the tool frame of the
/// program's TCP relative to tool0 gives the `tooldata`).
pub fn rapid_module(
    program: &TaughtProgram,
    arm: &OpwArm,
    options: &RapidOptions,
) -> Result<String> {
    if program.targets.is_empty() {
        return Err(Error::InvalidArgument {
            name: "program".into(),
            message: "has no taught targets to export".into(),
        });
    }
    // The tool's load from the robot's URDF (its links after the flange).
    let load = super::tool_load(arm)?;
    let valid_ident = |s: &str| {
        !s.is_empty()
            && s.len() <= RAPID_IDENTIFIER_MAX
            && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if is_rapid_reserved(&options.module_name) {
        return Err(Error::InvalidArgument {
            name: "module name".into(),
            message: format!(
                "`{}` is a RAPID reserved word (RAPID ignores case): choose another name",
                options.module_name
            ),
        });
    }
    if let Some(fixed) = FIXED_NAMES
        .iter()
        .find(|n| n.eq_ignore_ascii_case(&options.module_name))
    {
        return Err(Error::InvalidArgument {
            name: "module name".into(),
            message: format!(
                "`{}` is the name of the module's own `{fixed}` (RAPID ignores case): choose another name",
                options.module_name
            ),
        });
    }
    if !valid_ident(&options.module_name) {
        return Err(Error::InvalidArgument {
            name: "module name".into(),
            message: format!(
                "`{}` is not a RAPID identifier (a letter, then letters, digits or _, ≤ 32)",
                options.module_name
            ),
        });
    }
    let q0 = program.targets[0].joints_rad;
    let tool0_from_tcp =
        arm.forward(&q0, "tool0")?.inverse() * arm.forward(&q0, &program.tip_frame)?;
    let bf_from_pf = program.fixture.bf_from_pf;
    let pf_from_bf = bf_from_pf.inverse();
    // RAPID names are case-insensitive: `pBead01` and `pbead01` are one name, and a target
    // named `Approach` would declare `pApproach` a second time.
    let mut names: std::collections::HashMap<String, String> = FIXED_NAMES
        .iter()
        .chain(std::iter::once(&options.module_name.as_str()))
        .map(|n| (n.to_ascii_uppercase(), format!("the module's own `{n}`")))
        .collect();
    for t in &program.targets {
        let name = robtarget_name(&t.id);
        if is_rapid_reserved(&name) {
            return Err(Error::InvalidArgument {
                name: format!("target `{}`", t.id),
                message: format!(
                    "its RAPID name `{name}` is a RAPID reserved word (RAPID ignores case): rename the target"
                ),
            });
        }
        if let Some(other) = names.insert(name.to_ascii_uppercase(), format!("target `{}`'s", t.id))
        {
            return Err(Error::InvalidArgument {
                name: format!("target `{}`", t.id),
                message: format!(
                    "its RAPID name `{name}` is {other} in RAPID, which ignores case: rename the target"
                ),
            });
        }
    }
    let standoff = Translation3::new(0.0, 0.0, -options.standoff_m);
    let first = &program.targets[0];
    let last = program.targets.last().expect("non-empty");
    let robtarget = |name: &str, bf_from_tcp: &Isometry3<f64>, q: &[f64; 6]| {
        let c = configuration(&arm.chain, q);
        let in_wobj = pf_from_bf * bf_from_tcp;
        format!(
            "CONST robtarget {name}:=[{},{},[{},{},{},{}],[9E9,9E9,9E9,9E9,9E9,9E9]];",
            pos_mm(&in_wobj.translation.vector),
            quat(&in_wobj.rotation),
            c.cf1,
            c.cf4,
            c.cf6,
            c.cfx
        )
    };
    let mut m = String::new();
    let _ = writeln!(m, "MODULE {}", options.module_name);
    let _ = writeln!(
        m,
        "  ! Taught by teachless: {} targets, TCP `{}`; poses in the fixture frame wFixture.",
        program.targets.len(),
        program.tip_frame
    );
    let _ = writeln!(
        m,
        "  PERS tooldata tGlue:=[TRUE,{},[{:.3},{},[1,0,0,0],0,0,0]];",
        pose_data(&tool0_from_tcp),
        load.mass_kg,
        pos_mm(&load.cog_tool0_m)
    );
    let _ = writeln!(
        m,
        "  PERS wobjdata wFixture:=[FALSE,TRUE,\"\",{},[[0,0,0],[1,0,0,0]]];",
        pose_data(&bf_from_pf)
    );
    let _ = writeln!(m, "  {}", speed("vBead", options.process_speed_m_s));
    let _ = writeln!(m, "  {}", speed("vApproach", options.approach_speed_m_s));
    let z = options.process_zone_m * 1e3;
    // zonedata: [finep, pzone_tcp, pzone_ori, pzone_eax, zone_ori, zone_leax, zone_reax].
    let _ = writeln!(
        m,
        "  CONST zonedata zBead:=[FALSE,{z:.2},{:.2},{:.2},{:.2},{:.2},{:.2}];",
        1.5 * z,
        1.5 * z,
        0.15 * z,
        1.5 * z,
        0.15 * z
    );
    let _ = writeln!(
        m,
        "  {}",
        robtarget(
            "pApproach",
            &(first.bf_from_tool * standoff),
            &first.joints_rad
        )
    );
    for t in &program.targets {
        let _ = writeln!(
            m,
            "  {}",
            robtarget(&robtarget_name(&t.id), &t.bf_from_tool, &t.joints_rad)
        );
    }
    let _ = writeln!(
        m,
        "  {}",
        robtarget(
            "pRetreat",
            &(last.bf_from_tool * standoff),
            &last.joints_rad
        )
    );
    let _ = writeln!(m);
    let _ = writeln!(m, "  PROC main()");
    let _ = writeln!(
        m,
        "    MoveJ pApproach,vApproach,fine,tGlue\\WObj:=wFixture;"
    );
    let (moves, ends) = path_moves(program, options.circular_moves);
    let by_id: std::collections::HashMap<&str, &crate::engine::TaughtTarget> =
        program.targets.iter().map(|t| (t.id.as_str(), t)).collect();
    let via_of = |end: &str| -> Option<String> {
        let k = program.targets.iter().position(|t| t.id == end)?;
        Some(robtarget_name(&program.targets[k.checked_sub(1)?].id))
    };
    for (k, (mv, end)) in moves.iter().zip(&ends).enumerate() {
        // The bead starts at its first point and stops at its last: fine there.
        let zone = if k == 0 || k + 1 == moves.len() {
            "fine"
        } else {
            "zBead"
        };
        let to = robtarget_name(&by_id[end.as_str()].id);
        match mv {
            PathMove::Linear { .. } => {
                let _ = writeln!(m, "    MoveL {to},vBead,{zone},tGlue\\WObj:=wFixture;");
            }
            PathMove::Circular { .. } => {
                let via = via_of(end).ok_or_else(|| Error::InvalidArgument {
                    name: format!("target `{end}`"),
                    message: "a circular move ends here, but no target before it is its via".into(),
                })?;
                let _ = writeln!(
                    m,
                    "    MoveC {via},{to},vBead,{zone},tGlue\\WObj:=wFixture;"
                );
            }
        }
    }
    let _ = writeln!(
        m,
        "    MoveL pRetreat,vApproach,fine,tGlue\\WObj:=wFixture;"
    );
    let _ = writeln!(m, "  ENDPROC");
    let _ = writeln!(m, "ENDMODULE");
    Ok(m)
}
