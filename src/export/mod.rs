//! The taught program for the controller and for people: an ABB RAPID module, and the same
//! poses as JSON and CSV; and the controller's RAPID server module for a cell.

mod poses;
mod rapid;
mod rapid_server;
mod tool_load;

pub use poses::{pose_rows, poses_csv, poses_json, PoseRow};
pub use rapid::{
    is_rapid_reserved, rapid_module, robtarget_name, write_program_exports, RapidOptions,
    RAPID_IDENTIFIER_MAX, RAPID_RESERVED_WORDS, RAPID_STRING_MAX,
};
pub use rapid_server::{rapid_server_module, RAPID_SERVER_TEMPLATE};
pub use tool_load::{tool_load, ToolLoad};
