//! A teach target: where the tool tip must go on the part, in PF, and along which axis.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// One target as written in a scene or cell file (`[[targets]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// The target's name (reports, program, errors).
    pub id: String,
    /// Where the tool tip goes, in PF (m).
    pub position_pf_m: [f64; 3],
    /// The tool axis (the tip frame's z, pointing from the tool into the part) in PF; need not
    /// be unit. Default `[0, -1, 0]`: straight down onto the fixture plate.
    #[serde(default = "default_axis")]
    pub tool_z_pf: [f64; 3],
    /// The tool's spin about its axis (deg). Left out, the engine picks the spin that keeps
    /// the LED facing the cameras (a glue nozzle is symmetric).
    #[serde(default)]
    pub spin_deg: Option<f64>,
    /// How the repeat reaches this target from the one before it (default: a straight line).
    #[serde(default, skip_serializing_if = "Motion::is_line")]
    pub motion: Motion,
}

/// How the repeat moves to a target from the previous one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// A straight line (MoveL).
    #[default]
    Line,
    /// The via point of a circular move (MoveC) that ends at the next target.
    ArcVia,
    /// The end point of a circular move through the previous target.
    ArcEnd,
}

impl Motion {
    /// Whether this is [`Motion::Line`].
    pub fn is_line(&self) -> bool {
        *self == Motion::Line
    }
}

fn default_axis() -> [f64; 3] {
    [0.0, -1.0, 0.0]
}

impl Target {
    /// The target position in PF (m).
    pub fn position_pf(&self) -> Vector3<f64> {
        Vector3::from(self.position_pf_m)
    }

    /// Checks the numbers; the error names the target.
    pub fn validate(&self) -> Result<()> {
        let name = |k: &str| format!("target {:?} {k}", self.id);
        if self.id.trim().is_empty() {
            return Err(Error::InvalidArgument {
                name: "target id".into(),
                message: "is empty".into(),
            });
        }
        if !self.position_pf_m.iter().all(|v| v.is_finite()) {
            return Err(Error::InvalidArgument {
                name: name("position_pf_m"),
                message: format!("{:?} is not finite", self.position_pf_m),
            });
        }
        let z = Vector3::from(self.tool_z_pf);
        if !(z.iter().all(|v| v.is_finite()) && z.norm() > 1e-9) {
            return Err(Error::InvalidArgument {
                name: name("tool_z_pf"),
                message: format!("{:?} is not a direction", self.tool_z_pf),
            });
        }
        if let Some(s) = self.spin_deg {
            if !s.is_finite() {
                return Err(Error::InvalidArgument {
                    name: name("spin_deg"),
                    message: format!("{s} is not finite"),
                });
            }
        }
        Ok(())
    }

    /// The tool pose in PF: tip at the target, z along `tool_z_pf`, and x the unit component
    /// of `x_hint_pf` orthogonal to z. With `spin_deg` given the hint is not used: x starts
    /// from PF's x axis (y if that is the tool axis) and turns by `spin_deg` about z.
    pub fn pf_from_tool(&self, x_hint_pf: &Vector3<f64>) -> Isometry3<f64> {
        let z = Vector3::from(self.tool_z_pf).normalize();
        let hint = if self.spin_deg.is_some() {
            Vector3::x()
        } else {
            *x_hint_pf
        };
        let mut x = hint - hint.dot(&z) * z;
        if x.norm() < 1e-9 {
            x = z.cross(&Vector3::x());
            if x.norm() < 1e-9 {
                x = z.cross(&Vector3::y());
            }
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let rot = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        let mut q = UnitQuaternion::from_rotation_matrix(&rot);
        if let Some(s) = self.spin_deg {
            q *= UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s.to_radians());
        }
        Isometry3::from_parts(Translation3::from(self.position_pf()), q)
    }
}
