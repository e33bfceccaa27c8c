//! What the engine's cameras saw over a run: bursts asked for, bursts that gave nothing, and
//! LED candidates it refused (mirror images, lights outside the gate, ambiguous pairs). A
//! rehearsal's `report.json` carries them as `vision`; studies sum them over trials.

use serde::{Deserialize, Serialize};

/// Counts of the engine's observations (each camera's burst counts once).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionCounts {
    /// LED bursts: one per camera per observation, a retry counted again.
    pub led_bursts: usize,
    /// Of those, the bursts whose camera gave no accepted LED (after a retry, each
    /// observation's final answer counted once).
    pub led_missed: usize,
    /// LED candidates reported by the cameras and not used.
    pub led_candidates_rejected: usize,
    /// LED bursts refused because their view changed between frames (someone passing, the
    /// camera knocked) and captured again ([`crate::Error::ViewChanged`]); not in `led_bursts`.
    #[serde(default)]
    pub led_bursts_view_changed: usize,
    /// Cue bursts: one per camera per look at the fixture.
    pub cue_bursts: usize,
    /// Cues not found, summed over the cue bursts (a burst that finds 2 of 3 counts 1).
    pub cue_missed: usize,
}

impl VisionCounts {
    /// The sum of two tallies (a study pools its trials).
    pub fn add(&mut self, other: &VisionCounts) {
        self.led_bursts += other.led_bursts;
        self.led_missed += other.led_missed;
        self.led_candidates_rejected += other.led_candidates_rejected;
        self.led_bursts_view_changed += other.led_bursts_view_changed;
        self.cue_bursts += other.cue_bursts;
        self.cue_missed += other.cue_missed;
    }

    /// Counts one cue burst that found `found` of `expected` cues.
    pub fn count_cues(&mut self, found: usize, expected: usize) {
        self.cue_bursts += 1;
        self.cue_missed += expected.saturating_sub(found);
    }
}

impl std::fmt::Display for VisionCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "LED in {} of {} bursts ({} candidates refused: mirror images, lights outside the \
             gate, ambiguous pairs); cues: {} missed in {} bursts",
            self.led_bursts - self.led_missed,
            self.led_bursts,
            self.led_candidates_rejected,
            self.cue_missed,
            self.cue_bursts
        )?;
        if self.led_bursts_view_changed > 0 {
            write!(
                f,
                "; {} LED bursts captured again: the view changed during them (someone passing?)",
                self.led_bursts_view_changed
            )?;
        }
        Ok(())
    }
}
