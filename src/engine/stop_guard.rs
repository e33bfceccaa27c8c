//! The robot is told to stop whenever a stage of the engine ends in an error — or unwinds from
//! a panic — so that no error path leaves a live arm to its last command. Every public stage
//! of [`Engine`] runs through [`Engine::guarded`]; the stages that call other stages call
//! their unguarded bodies, so one error stops the cell once.

use super::{Cell, Engine};
use crate::error::Result;

/// Stops the cell when dropped while armed: a stage that unwinds (a panic) still stops it.
struct StopOnDrop<'c> {
    cell: &'c mut dyn Cell,
    armed: bool,
}

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        if self.armed {
            // Unwinding: nothing to report the stop's own failure to.
            let _ = self.cell.stop();
        }
    }
}

impl Engine {
    /// Runs `stage` on `cell`; on an error, tells the cell to stop (`Cell::stop`), says so
    /// and keeps it in the notes, then returns the stage's error (a failed stop is said too,
    /// and does not hide it).
    pub(super) fn guarded<T>(
        &mut self,
        cell: &mut dyn Cell,
        stage: impl FnOnce(&mut Self, &mut dyn Cell) -> Result<T>,
    ) -> Result<T> {
        let mut guard = StopOnDrop { cell, armed: true };
        let result = stage(self, &mut *guard.cell);
        guard.armed = false;
        if let Err(e) = &result {
            let note = match guard.cell.stop() {
                Ok(()) => format!("stopped the robot after an error: {e}"),
                Err(s) => format!("stopping the robot after an error ({e}) failed too: {s}"),
            };
            self.say(&note);
            self.notes.push(note);
        }
        result
    }
}
