//! # teachless
//!
//! Vision-based teach/repeat programming of industrial robots: a stereo pair watches a
//! blinking LED on the tool and three fiducials on the part's fixture, re-estimates its CAHVOR
//! camera models from the robot's own reported positions, and reaches targets defined in the
//! part's frame by iterative approach (Perrollaz et al., ICRA 2012).
//!
//! Conventions (units, frames BF / PF / CS_i, pixel origin) are defined once in
//! `docs/conventions.md`: metres, radians and seconds inside; transforms named `a_from_b`.
#![warn(missing_docs)]

pub mod atomic_file;
pub mod cad;
pub mod camera;
pub mod cli;
pub mod design;
pub mod engine;
pub mod error;
pub mod export;
pub mod fixture_frame;
#[cfg(unix)]
pub mod hardware;
pub mod interrupt;
pub mod robot;
pub mod sim;
pub mod study;
pub mod table;
pub mod vision;

pub use error::{Error, Result};
