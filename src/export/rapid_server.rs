//! The controller's side of the serial protocol, `TeachlessServer.mod`, for one cell: the RAPID
//! server module (`rapid_server_template.mod`) with the cell file's `[safety]` written into
//! its limits, so that the PC's checks ([`crate::hardware::Safety`]) and the controller's
//! cannot differ. `robots/abb_irb140/rapid/TeachlessServer.mod` is this module for
//! `scenes/abb_cell.toml` (a test keeps it so).

use std::fmt::Write as _;

use super::ToolLoad;
use crate::error::Result;
use crate::hardware::Safety;

/// The module's text with `{{NAME}}` placeholders for the cell's limits and the tool's load.
pub const RAPID_SERVER_TEMPLATE: &str = include_str!("rapid_server_template.mod");

/// A number as RAPID reads it: the shortest decimal that is the same `f64`.
fn rapid_num(x: f64) -> String {
    let mut s = String::new();
    let _ = write!(s, "{x}");
    s
}

/// The server module for a cell whose limits are `safety` (validated here), from a cell file
/// named `cell` (written into the module's header), with the tool's `load` in its `tooldata`
/// ([`super::tool_load`] of the cell's robot).
pub fn rapid_server_module(safety: &Safety, cell: &str, load: &ToolLoad) -> Result<String> {
    safety.validate()?;
    let (lo, hi) = (safety.work_zone_min_mm, safety.work_zone_max_mm);
    let cog = load.cog_tool0_m * 1e3;
    let values = [
        ("CELL", cell.replace(['\n', '\r'], " ")),
        ("ZONE_MIN_X", rapid_num(lo[0])),
        ("ZONE_MIN_Y", rapid_num(lo[1])),
        ("ZONE_MIN_Z", rapid_num(lo[2])),
        ("ZONE_MAX_X", rapid_num(hi[0])),
        ("ZONE_MAX_Y", rapid_num(hi[1])),
        ("ZONE_MAX_Z", rapid_num(hi[2])),
        ("MAX_TCP_SPEED", rapid_num(safety.max_tcp_speed_mm_s)),
        (
            "MAX_JOINT_FRACTION",
            rapid_num(safety.max_joint_speed_fraction),
        ),
        ("TOOL_MASS_KG", format!("{:.3}", load.mass_kg)),
        (
            "TOOL_COG_MM",
            format!("{:.4},{:.4},{:.4}", cog.x, cog.y, cog.z),
        ),
    ];
    let mut text = RAPID_SERVER_TEMPLATE.to_string();
    for (name, value) in values {
        text = text.replace(&format!("{{{{{name}}}}}"), &value);
    }
    debug_assert!(!text.contains("{{"), "a placeholder left in the template");
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_placeholder_is_filled_with_the_cells_limits() {
        let safety = Safety {
            work_zone_min_mm: [200.0, -450.0, 100.0],
            work_zone_max_mm: [850.0, 450.5, 800.0],
            max_tcp_speed_mm_s: 150.0,
            max_joint_speed_fraction: 0.25,
        };
        let load = ToolLoad {
            mass_kg: 0.7,
            cog_tool0_m: nalgebra::Vector3::new(-0.0193, 0.0, 0.0543),
        };
        let m = rapid_server_module(&safety, "cells/a.toml", &load).unwrap();
        assert!(
            m.contains("[0.700,[-19.3000,0.0000,54.3000],[1,0,0,0],0,0,0]"),
            "{m}"
        );
        assert!(!m.contains("{{"), "{m}");
        for line in [
            "CONST num ZONE_MIN_X := 200;",
            "CONST num ZONE_MIN_Y := -450;",
            "CONST num ZONE_MAX_Y := 450.5;",
            "CONST num MAX_TCP_SPEED := 150;",
            "CONST num MAX_JOINT_FRACTION := 0.25;",
        ] {
            assert!(m.contains(line), "{line}");
        }
        assert!(m.contains("generated from cells/a.toml"));
        // A zone that is not a box is refused, naming the key.
        let bad = Safety {
            work_zone_max_mm: [100.0, 450.0, 800.0],
            ..safety
        };
        let e = rapid_server_module(&bad, "x", &load)
            .unwrap_err()
            .to_string();
        assert!(e.contains("work_zone_min_mm"), "{e}");
    }
}
