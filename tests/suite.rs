//! The integration tests, one module per file of this folder, built as one test binary: one
//! link instead of one per file, and one test harness that keeps both cores busy while a long
//! test runs (`cargo test --release` runs them all; `cargo test --release engine::` one file's).

mod common;

mod arm_dynamics;
mod cad_bracket;
mod cad_cli;
mod cad_targets;
mod cahvor_file;
mod camera_example;
mod camera_fit;
mod camera_interop;
mod camera_jacobian;
mod camera_reference;
mod clearance;
mod cli;
mod design;
mod engine;
mod export_rapid;
mod fixture_cues;
mod hardware_cli;
mod hardware_link;
mod hardware_protocol;
mod layering;
mod mutations;
mod rapid_server;
mod report_html;
mod robot_error_model;
mod robot_kinematics;
mod sim_physics;
mod sim_render;
mod sim_twin;
mod sim_world;
mod study;
mod triangulate;
mod vision_bayer;
mod vision_cli;
mod vision_fiducial;
mod vision_led;
