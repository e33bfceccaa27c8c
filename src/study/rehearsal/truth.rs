//! GROUND TRUTH measurements of a rehearsal (the study's side, never the engine's): each
//! taught pose's true tip against the true target, the baseline's, the true error after each
//! approach step, and the repeat's.

use nalgebra::{Isometry3, Point3, Vector3};

use super::report::{wrist_margin_deg, TargetReport};
use crate::engine::{path_moves, SampleStage, Target, TaughtProgram};
use crate::error::{Error, Result};
use crate::sim::TwinWorld;
use crate::study::Recorder;

/// Measures a program against the twin's truth: per target the true tip at the taught joints
/// vs the true target, and the baseline's pose (`baseline_bf_from_pf`, if given) likewise.
pub(super) fn measure(
    twin: &TwinWorld,
    targets: &[Target],
    program: &TaughtProgram,
    baseline_bf_from_pf: Option<&Isometry3<f64>>,
) -> Result<Vec<TargetReport>> {
    let truth_pf = twin.truth().bf_from_pf;
    let tip = &program.tip_frame;
    let mut out = Vec::new();
    for t in &program.targets {
        let spec = targets
            .iter()
            .find(|s| s.id == t.id)
            .ok_or_else(|| Error::InvalidArgument {
                name: "program".into(),
                message: format!("target {:?} is not in the scene", t.id),
            })?;
        let target_bf = truth_pf * Point3::from(spec.position_pf());
        let at = twin.truth_at(&t.joints_rad)?;
        let error_mm = (at.tip_bf - target_bf.coords).norm() * 1e3;
        let tool0_from_tip = twin.arm().forward(&t.joints_rad, "tool0")?.inverse()
            * twin.arm().forward(&t.joints_rad, tip)?;
        let true_rot = at.bf_from_tool0.rotation * tool0_from_tip.rotation;
        let want_rot = truth_pf.rotation * t.pf_from_tool.rotation;
        let error_deg = true_rot.angle_to(&want_rot).to_degrees();
        let baseline_error_mm = match baseline_bf_from_pf {
            Some(b) => {
                let goal = b * t.pf_from_tool;
                let q = twin.arm().inverse_nearest(&goal, tip, &t.joints_rad)?;
                (twin.truth_at(&q)?.tip_bf - target_bf.coords).norm() * 1e3
            }
            None => f64::NAN,
        };
        let tip_pf = truth_pf.inverse() * Point3::from(at.tip_bf);
        out.push(TargetReport {
            id: t.id.clone(),
            steps: t.steps,
            error_mm,
            error_deg,
            baseline_error_mm,
            repeat_error_mm: None,
            taught_bf_mm: (t.bf_from_tool.translation.vector * 1e3).into(),
            true_tip_pf_mm: (tip_pf.coords * 1e3).into(),
            height_mm: twin.height_above_part(&at.tip_bf) * 1e3,
            step_errors_mm: Vec::new(),
            final_distance_mm: t.final_distance_m * 1e3,
            led_misses: t.led_misses,
            wrist_margin_deg: wrist_margin_deg(&t.joints_rad),
        });
    }
    Ok(out)
}

/// The true error after each approach step, per target: the linear moves the recorder saw
/// while the engine taught that target (keyed by the stage the engine announced, so a note or
/// a skipped target cannot shift them), which are its `steps` approach moves and the retreat.
/// A run of another length (a redetection's moves, say) is left out, not guessed.
pub(super) fn add_step_errors(cell: &Recorder, targets: &[Target], reports: &mut [TargetReport]) {
    let truth_pf = cell.twin().truth().bf_from_pf;
    for r in reports.iter_mut() {
        let Some(spec) = targets.iter().find(|s| s.id == r.id) else {
            continue;
        };
        let run: Vec<Vector3<f64>> = cell
            .linear_moves()
            .iter()
            .filter(|(stage, _)| {
                matches!(stage, Some(SampleStage::Teach { target }) if *target == r.id)
            })
            .map(|(_, tip)| *tip)
            .collect();
        if run.len() != r.steps + 1 {
            continue;
        }
        let target_bf = (truth_pf * Point3::from(spec.position_pf())).coords;
        r.step_errors_mm = run[..r.steps]
            .iter()
            .map(|p| (p - target_bf).norm() * 1e3)
            .collect();
    }
}

/// The repeat's tip error per target: where a move ended at the target, the true tip there;
/// a via point of a circular move (or one a straight move skipped), the closest the true
/// tip's trace came to it.
pub(super) fn add_repeat_errors(
    twin: &TwinWorld,
    targets: &[Target],
    program: &TaughtProgram,
    circular: bool,
    reports: &mut [TargetReport],
) {
    let truth_pf = twin.truth().bf_from_pf;
    let (_, ends) = path_moves(program, circular);
    for r in reports.iter_mut() {
        let Some(spec) = targets.iter().find(|s| s.id == r.id) else {
            continue;
        };
        let target_bf = (truth_pf * Point3::from(spec.position_pf())).coords;
        r.repeat_error_mm = match ends.iter().position(|e| *e == r.id) {
            Some(k) => twin
                .path_tips()
                .get(k)
                .map(|tip| (tip - target_bf).norm() * 1e3),
            None => twin
                .path_trace()
                .iter()
                .map(|p| (p - target_bf).norm() * 1e3)
                .reduce(f64::min),
        };
    }
}
