//! The part from CAD: its mesh (OBJ or STL, in a declared unit), the glue bead described on
//! it (a path file), and the teach targets extracted from both — every bead point projected
//! onto the surface, the tool axis from the surface normal, tilt and travel direction — with
//! the bead split into straight segments and circular arcs so that the repeat can send MoveC
//! where the bead curves.
//!
//! Everything here is in PF (the fixture frame the CAD is drawn in), metres inside.

mod extract;
mod glue_path;
mod part_mesh;
mod segmentation;
mod stl;
mod units;

pub use extract::{extract_targets, BeadPoint, ExtractedPath};
pub use glue_path::{GluePath, PathSegmentSpec};
pub use part_mesh::{PartMesh, SurfacePoint};
pub use segmentation::{fit_circle, split_lines_and_arcs, BeadPiece};
pub use stl::read_stl;
pub use units::LengthUnit;
