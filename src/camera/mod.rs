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
mod mrcal_file;
mod observation;
mod opencv_file;
mod opencv_model;
mod pinhole;
mod ray;
mod skew;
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
pub use mrcal_file::{cameramodel_text, parse_cameramodel, read_cameramodel, CameraModelRead};
pub use observation::Observation;
pub use opencv_file::{
    opencv_yaml, parse_opencv_yaml, read_opencv_yaml, ros_camera_info_yaml, OpenCvFileNotes,
};
pub use opencv_model::{
    cahvor_from_opencv, opencv_from_cahvor, Conversion, DistortionModel, OpenCvCamera, EXACT_PX,
};
pub use pinhole::{Intrinsics, Pinhole};
pub use ray::Ray;
pub use skew::{
    image_grid, measured_image, mrcal_cahvor_reading, reading_error_px, skew_dropped, skew_rad,
    skew_reader_error_px, SkewReport, READING_DEPTHS_M,
};
pub use triangulate::{triangulate, Triangulation};
