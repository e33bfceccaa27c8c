//! The taught program as the controller runs it: straight and circular moves through the
//! taught poses.

use super::cell::PathMove;
use super::program::TaughtProgram;
use super::target::Motion;

/// The program's moves through its taught poses, each named by the target it ends at: a
/// straight move to each, except that a target marked `arc_via` followed by one marked
/// `arc_end` make one circular move — or, without `circular`, one straight move to the end
/// (the via unused). A via whose end was not taught is reached in a straight line.
pub fn path_moves(program: &TaughtProgram, circular: bool) -> (Vec<PathMove>, Vec<String>) {
    let t = &program.targets;
    let mut moves = Vec::with_capacity(t.len());
    let mut names = Vec::with_capacity(t.len());
    let mut k = 0;
    while k < t.len() {
        let pairs =
            k + 1 < t.len() && t[k].motion == Motion::ArcVia && t[k + 1].motion == Motion::ArcEnd;
        if pairs {
            let to = t[k + 1].bf_from_tool;
            moves.push(if circular {
                PathMove::Circular {
                    via: t[k].bf_from_tool,
                    to,
                }
            } else {
                PathMove::Linear { to }
            });
            names.push(t[k + 1].id.clone());
            k += 2;
        } else {
            moves.push(PathMove::Linear {
                to: t[k].bf_from_tool,
            });
            names.push(t[k].id.clone());
            k += 1;
        }
    }
    (moves, names)
}
