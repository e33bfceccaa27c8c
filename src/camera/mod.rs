//! Camera geometry: the CAHVOR model, its estimation, files and triangulation.
//!
//! Frames and units (see docs/conventions.md): models map BF points (m) to CS_i pixels
//! (u right, v down, (0, 0) the centre of the top-left pixel).

mod cahv;
mod cahvor;
mod cahvor_file;
mod disc_image;
mod dlt;
mod extrinsic;
mod fit;
mod internal;
mod observation;
mod pinhole;
mod ray;
mod triangulate;
mod unit_vector;

pub use cahv::Cahv;
pub use cahvor::{Cahvor, Projection, CAHVOR_PARAMS};
pub use cahvor_file::{read_cahvor, CameraModelFile, ModelKind};
pub use disc_image::disc_image_centre;
pub use dlt::{cahv_from_projection_matrix, dlt};
pub use extrinsic::{fit_extrinsics, initial_cahvor_from_nominal, ExtrinsicFit};
pub use fit::{
    fit_cahvor, fit_cahvor_from_dlt, point_spread_ratio, FitOptions, FitReport, FitStatus,
};
pub use internal::Internal;
pub use observation::Observation;
pub use pinhole::{Intrinsics, Pinhole};
pub use ray::Ray;
pub use triangulate::{triangulate, Triangulation};
