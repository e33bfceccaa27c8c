//! Vision: the blinking LED on the tool and the circular fiducials on the fixture, found in
//! camera frames with sub-pixel centres in CS_i (px; u right, v down, (0, 0) the centre of the
//! top-left pixel).

mod bayer;
mod blink_code;
mod burst_stats;
mod components;
mod ellipse_fit;
mod fiducial;
mod frame_io;
mod led;
mod overlay;

pub use bayer::{demosaic_bilinear, mosaic_of, site_channel};
pub use blink_code::{
    code_score, identify_blink, led_signal, on_fraction, BlinkCode, MIN_CODE_MARGIN, MIN_CODE_SCORE,
};
pub use burst_stats::{
    BurstStats, GAIN_TOLERANCE, MAX_BURST_FRAMES, VIEW_CHANGE_DN, VIEW_CHANGE_FRACTION,
};
pub use ellipse_fit::{fit_ellipse, EllipseFit};
pub use fiducial::{detect_fiducials, FiducialDetection, FiducialOptions};
pub use frame_io::{read_frame, write_png};
pub use led::{
    detect_coded_leds, detect_leds, detect_leds_in_stats, LedCentre, LedDetection, LedOptions,
};
pub use overlay::{draw_fiducials, draw_label, draw_leds, LABEL_ADVANCE_PX};
