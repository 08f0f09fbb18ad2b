//! The action table: what each action is (its definition, `'static`, checked at build time)
//! and where it stands (state, step, earliest time, mutable during the match).
use crate::TableError;
use pathfinding::{Point, TABLE_X_MM, TABLE_Y_MM};

/// Length of a match, ms.
pub const MATCH_MS: u32 = 90_000;
/// Steps an action may have.
pub const MAX_STEPS: usize = 16;
/// How long a failed action waits before it may be chosen again (the seed's 5 s).
pub const RETRY_DELAY_MS: u32 = 5_000;

/// The seed's action states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ActionState {
    /// Never to be done (this robot cannot, or its start point is invalid).
    Impossible,
    /// To do (possibly resumed at its step).
    Waiting,
    /// Being done by this robot.
    InProgress,
    /// Being done by the other robot (shared over XBee).
    InProgressByOther,
    /// Done.
    Done,
}

/// Which robots may perform an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Robots {
    /// The big robot only.
    Big,
    /// The small robot only.
    Small,
    /// Either.
    Both,
}

/// One robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Robot {
    /// The big robot.
    Big,
    /// The small robot.
    Small,
}

impl Robots {
    /// Whether `robot` may perform the action.
    pub const fn includes(self, robot: Robot) -> bool {
        matches!(
            (self, robot),
            (Robots::Both, _) | (Robots::Big, Robot::Big) | (Robots::Small, Robot::Small)
        )
    }
}

/// The team colour. Tables are written for yellow (`x < 1500`); green mirrors X.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Colour {
    /// The side the tables are written for.
    Yellow,
    /// Mirrored: `x → 3000 − x`.
    Green,
}

impl Colour {
    /// A table point as this colour plays it.
    pub const fn apply(self, p: Point) -> Point {
        match self {
            Colour::Yellow => p,
            Colour::Green => Point::new(TABLE_X_MM - p.x, p.y),
        }
    }
}

/// One step of an action's step machine. Steps run in order; an action resumes at the step it
/// stopped at (the seed's `Step`), so a step that has completed is never done twice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Drive to a point (yellow coordinates) through the navigator. Fails when the navigator
    /// finds no path, or after the action's move timeout.
    Go(Point),
    /// Send one `MoveServos` (global servo id, destination, max torque) and wait until the
    /// servos have arrived (`time_ms`).
    Servos {
        /// Move duration, ms.
        time_ms: u16,
        /// `(global id, destination, max torque)` triples.
        servos: &'static [(u8, u16, u16)],
    },
    /// Wait.
    Wait(u16),
}

/// What an action is: the seed's structure minus its mutable part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionDef {
    /// Name, for logs.
    pub name: &'static str,
    /// Points scored when done.
    pub points: u16,
    /// Priority (forces the selection's hand).
    pub priority: i16,
    /// Where the action is played from (yellow coordinates): scored by A* cost.
    pub start: Point,
    /// Not before this match time, ms.
    pub earliest_ms: u32,
    /// Not after this match time, ms.
    pub latest_ms: u32,
    /// Which robot may do it.
    pub robots: Robots,
    /// The step machine.
    pub steps: &'static [Step],
}

/// Checks a table (usable in a `const` item: a malformed table then fails the build).
pub const fn check_table(defs: &[ActionDef]) -> Result<(), TableError> {
    let mut i = 0;
    while i < defs.len() {
        let d = &defs[i];
        let idx = i as u8;
        if d.steps.is_empty() {
            return Err(TableError::NoSteps(idx));
        }
        if d.steps.len() > MAX_STEPS {
            return Err(TableError::TooManySteps(idx));
        }
        if d.earliest_ms >= d.latest_ms || d.latest_ms > MATCH_MS {
            return Err(TableError::BadWindow(idx));
        }
        if !on_table(d.start) {
            return Err(TableError::StartOffTable(idx));
        }
        let mut s = 0;
        while s < d.steps.len() {
            match d.steps[s] {
                Step::Go(p) => {
                    if !on_table(p) {
                        return Err(TableError::StepOffTable(idx, s as u8));
                    }
                }
                Step::Servos { servos, .. } => {
                    if servos.is_empty() || servos.len() > bus_protocol::MAX_MOVE_SERVOS {
                        return Err(TableError::BadServoCount(idx, s as u8));
                    }
                    let mut k = 0;
                    while k < servos.len() {
                        if bus_protocol::GlobalServoId::new(servos[k].0).is_err() {
                            return Err(TableError::BadServoId(idx, s as u8, servos[k].0));
                        }
                        k += 1;
                    }
                }
                Step::Wait(_) => {}
            }
            s += 1;
        }
        let mut j = 0;
        while j < i {
            if str_eq(defs[j].name, d.name) {
                return Err(TableError::DuplicateName(idx));
            }
            j += 1;
        }
        i += 1;
    }
    Ok(())
}

const fn on_table(p: Point) -> bool {
    p.x >= 0 && p.x <= TABLE_X_MM && p.y >= 0 && p.y <= TABLE_Y_MM
}

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// An action during the match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Action {
    /// Its definition.
    pub def: &'static ActionDef,
    /// The seed's state.
    pub state: ActionState,
    /// The step to resume at.
    pub step: u8,
    /// Not before this match time, ms (moved on by a failure: the seed's `Time_to_Start`).
    pub earliest_ms: u32,
    /// Last A* cost to its start point, mm (`None`: unreachable, or not yet priced).
    pub cost_mm: Option<u32>,
}

impl Action {
    /// The action as the match starts.
    pub const fn new(def: &'static ActionDef) -> Action {
        Action {
            def,
            state: ActionState::Waiting,
            step: 0,
            earliest_ms: def.earliest_ms,
            cost_mm: None,
        }
    }

    /// Whether it may be chosen at `now_ms` (state and time window; the seed's test).
    pub fn available(&self, now_ms: u32) -> bool {
        self.state == ActionState::Waiting
            && self.earliest_ms <= now_ms
            && now_ms < self.def.latest_ms
    }
}
