//! The words of the IA's match log, shared by the image's defmt lines and the rig's native IA
//! board, so that the rig reads both alike (`match <what> key=value ...`, see
//! `specs/ia-log.md`).
use strategy::{Colour, Event, Interruption, Robot};

use super::lifecycle::EndReason;

/// The `event=` of an action line, or `None` for a strategy event that is not about one
/// action.
pub const fn action_event(e: &Event) -> Option<(u8, &'static str)> {
    match *e {
        Event::Selected { action, .. } => Some((action, "selected")),
        Event::StepDone { action, .. } => Some((action, "step-done")),
        Event::Done { action, .. } => Some((action, "done")),
        Event::Interrupted { action, .. } => Some((action, "interrupted")),
        Event::NothingToDo | Event::MatchEnd { .. } => None,
    }
}

/// The `why=` of an interruption.
pub const fn interruption(why: Interruption) -> &'static str {
    match why {
        Interruption::NoPath(_) => "no-path",
        Interruption::Timeout => "timeout",
        Interruption::MatchEnd => "match-end",
    }
}

/// The `why=` of the match's end.
pub const fn end_reason(why: EndReason) -> &'static str {
    match why {
        EndReason::Time => "time",
        EndReason::Estop => "estop",
        EndReason::BoardLost(_) => "board-lost",
    }
}

/// The `colour=`.
pub const fn colour(c: Colour) -> &'static str {
    match c {
        Colour::Yellow => "yellow",
        Colour::Green => "green",
    }
}

/// The `robot=`.
pub const fn robot(r: Robot) -> &'static str {
    match r {
        Robot::Big => "big",
        Robot::Small => "small",
    }
}
