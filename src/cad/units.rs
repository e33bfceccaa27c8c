//! Length units a CAD file may be drawn in.

use serde::{Deserialize, Serialize};

/// The unit of a mesh's coordinates, declared in the glue-path file (`unit = "mm"`): mesh
/// formats carry none, and a part read in the wrong unit is a thousand times off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    /// Metres.
    #[serde(rename = "m")]
    Metre,
    /// Millimetres.
    #[serde(rename = "mm")]
    Millimetre,
    /// Inches.
    #[serde(rename = "in")]
    Inch,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Millimetre => 1e-3,
            LengthUnit::Inch => 0.0254,
        }
    }

    /// The unit's symbol, as written in files.
    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Metre => "m",
            LengthUnit::Millimetre => "mm",
            LengthUnit::Inch => "in",
        }
    }
}
