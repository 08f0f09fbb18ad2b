//! # IA strategy
//!
//! The seed's strategy, `no_std` and allocation-free:
//!
//! - the **action table** ([`ActionDef`], checked by [`check_table`] in a `const` item so a
//!   malformed table fails the build; [`Action`] is its mutable part): state (impossible,
//!   waiting, in progress, in progress by the other robot, done), step, points, priority,
//!   start point, earliest and latest match time, which robot, and the step machine
//!   ([`Step`]s: drive, `MoveServos`, wait), resumable at its step like the seed's
//!   `Action_Bleu_Gobelets`;
//! - the **selection rule** ([`Strategy::select`], the seed's `Choose_Best_Action`): among the
//!   actions available in their time window that this robot may do, skip the unreachable;
//!   value = A* cost (mm) × `Kdistance` (negative) + points × `Kpts` + priority × `Kprio`;
//!   the best is chosen. One Dijkstra flood from the robot prices every start point at once
//!   (the same cost A* gives, tested);
//! - the **executor** ([`Strategy::tick`], every 100 ms): the chosen action runs until done
//!   or interrupted (no path, a move timing out), then the next is selected, until none is
//!   left or the 90 s match ends. An interrupted action goes back to waiting for 5 s and
//!   resumes at its step;
//! - [`game2015`]: the 2015 game's actions, mirrored for green by [`Colour`].
//!
//! Decisions beside the seed: the seed starts its search for the best value at 0 (an action
//! worth less is never chosen); here the best value wins whatever its sign, so a far but
//! only action is still done. Ties go to the first action in table order.
//!
//! ## Bad input
//! - A malformed table (no steps, empty or inverted time window, a point off the table, a bad
//!   servo id or count, a duplicate name, too many steps): [`TableError`], from
//!   [`check_table`] at build time (`const _: () = ...`) or from [`Strategy::new`].
//!
//!   A table checked in a `const` item compiles when it is well formed:
//!   ```
//!   use pathfinding::Point;
//!   use strategy::{check_table, ActionDef, Robots, Step};
//!   const TABLE: [ActionDef; 1] = [ActionDef {
//!       name: "cup", points: 4, priority: 0, start: Point::new(700, 1170),
//!       earliest_ms: 0, latest_ms: 85_000, robots: Robots::Both, steps: &[Step::Wait(100)],
//!   }];
//!   const _: () = assert!(check_table(&TABLE).is_ok());
//!   ```
//!   and fails the build when it is not (here, an inverted time window), naming the action
//!   (`error[E0080]: evaluation panicked: cup`):
//!   ```compile_fail,E0080
//!   use pathfinding::Point;
//!   use strategy::{check_table, ActionDef, Robots, Step};
//!   const TABLE: [ActionDef; 1] = [ActionDef {
//!       name: "cup", points: 4, priority: 0, start: Point::new(700, 1170),
//!       earliest_ms: 85_000, latest_ms: 0, robots: Robots::Both, steps: &[Step::Wait(100)],
//!   }];
//!   const _: () = match check_table(&TABLE) {
//!       Ok(()) => (),
//!       Err(e) => panic!("{}", e.action_name(&TABLE)),
//!   };
//!   ```
//! - Start points inside an obstacle: [`Strategy::check_start_points`] makes those actions
//!   `Impossible`. Start points unreachable at selection time are skipped; when none is left
//!   the tick reports [`Event::NothingToDo`] once and the robot waits.
#![no_std]
#![deny(missing_docs)]

mod brain;
pub mod game2015;
mod table;

pub use brain::{
    Config, Event, Interruption, Order, Strategy, TickOut, Weights, MAX_ACTIONS, MAX_EVENTS,
};
pub use table::{
    check_table, Action, ActionDef, ActionState, Colour, Robot, Robots, Step, MATCH_MS, MAX_STEPS,
    RETRY_DELAY_MS,
};

use core::fmt;

/// A malformed action table. Indices are the action's (and step's) position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TableError {
    /// Action `n` has no step.
    NoSteps(u8),
    /// Action `n` has more than [`MAX_STEPS`] steps.
    TooManySteps(u8),
    /// Action `n`'s window is empty, inverted or beyond the 90 s match.
    BadWindow(u8),
    /// Action `n`'s start point is off the table.
    StartOffTable(u8),
    /// Action `n`, step `s` drives off the table.
    StepOffTable(u8, u8),
    /// Action `n`, step `s` moves no servo or more than one `MoveServos` holds.
    BadServoCount(u8, u8),
    /// Action `n`, step `s` names servo `id`, not a global servo id (10..=159).
    BadServoId(u8, u8, u8),
    /// Action `n` has the name of an earlier action.
    DuplicateName(u8),
    /// More actions than [`MAX_ACTIONS`].
    TooManyActions(usize),
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            TableError::NoSteps(a) => write!(f, "action {a} has no step"),
            TableError::TooManySteps(a) => write!(f, "action {a} has more than {MAX_STEPS} steps"),
            TableError::BadWindow(a) => write!(
                f,
                "action {a}: its time window is empty, inverted or beyond the {MATCH_MS} ms match"
            ),
            TableError::StartOffTable(a) => write!(f, "action {a}: start point off the table"),
            TableError::StepOffTable(a, s) => {
                write!(f, "action {a}, step {s}: drives off the table")
            }
            TableError::BadServoCount(a, s) => write!(
                f,
                "action {a}, step {s}: moves no servo or more than {} servos",
                bus_protocol::MAX_MOVE_SERVOS
            ),
            TableError::BadServoId(a, s, id) => write!(
                f,
                "action {a}, step {s}: servo {id} is not a global servo id (10..=159)"
            ),
            TableError::DuplicateName(a) => {
                write!(f, "action {a} repeats an earlier action's name")
            }
            TableError::TooManyActions(n) => {
                write!(f, "{n} actions, more than the table's {MAX_ACTIONS}")
            }
        }
    }
}

impl core::error::Error for TableError {}

impl TableError {
    /// The name of the action at fault in `table` (`const`: a table checked in a `const` item
    /// fails the build naming it, `panic!("{}", e.action_name(&TABLE))`, since a constant's
    /// panic can carry one string and no formatting).
    pub const fn action_name(&self, table: &[ActionDef]) -> &'static str {
        let i = match *self {
            TableError::NoSteps(a)
            | TableError::TooManySteps(a)
            | TableError::BadWindow(a)
            | TableError::StartOffTable(a)
            | TableError::StepOffTable(a, _)
            | TableError::BadServoCount(a, _)
            | TableError::BadServoId(a, _, _)
            | TableError::DuplicateName(a) => a as usize,
            TableError::TooManyActions(_) => return "(the table: more actions than MAX_ACTIONS)",
        };
        if i < table.len() {
            table[i].name
        } else {
            "(an action past the table's end)"
        }
    }
}
