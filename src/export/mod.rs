//! The taught program for the controller and for people: an ABB RAPID module, and the same
//! poses as JSON and CSV.

mod poses;
mod rapid;

pub use poses::{pose_rows, poses_csv, poses_json, PoseRow};
pub use rapid::{
    is_rapid_reserved, rapid_module, robtarget_name, write_program_exports, RapidOptions,
    RAPID_IDENTIFIER_MAX, RAPID_RESERVED_WORDS, RAPID_STRING_MAX,
};
