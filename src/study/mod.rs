//! Studies on the twin: they drive the engine through the `Cell` trait and then, unlike the
//! engine, read the twin's ground truth to measure what the engine achieved.

mod compare;
mod detection_log;
mod html_report;
mod monte_carlo;
mod path_deviation;
mod plots;
mod recorder;
mod rehearsal;
mod stats;

pub use compare::{
    compare_csv, is_comparison, merge_comparisons, run_compare, CompareOptions, CompareRow,
};
pub use detection_log::{
    Detected, DetectionLog, DetectionRow, DetectionSummary, DETECTION_MATCH_PX,
};
pub use monte_carlo::{
    effective_jobs, merge_studies, read_trials, run_study, run_trial, summarise, summary_csv,
    sweep_points, trial_seed, write_summary, StudyOptions, StudySummary, Sweep, SweepPoint,
    TargetSummary, TrialRecord, TrialTarget, VaryValue,
};
pub use path_deviation::{deviation_on_curved, ideal_tip_path, Deviation, IdealPath};
pub use plots::{
    compare_plot, error_histograms, error_vs_step, fig5_top_view, sweep_plot, Distribution,
};
pub use recorder::{Recorder, MAX_FRAMES};
pub use rehearsal::{
    rehearse, wrist_margin_deg, ArcReport, RehearsalLink, RehearsalOptions, RehearsalReport,
    ReteachReport, Summary, TargetReport, WRIST_MARGIN_WARN_DEG,
};
pub use stats::percentile;
