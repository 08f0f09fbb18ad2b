//! Selection and execution: the IA's strategy task, ticked every 100 ms.
use crate::table::{
    check_table, Action, ActionDef, ActionState, Colour, Robot, Step, MATCH_MS, RETRY_DELAY_MS,
};
use crate::TableError;
use bus_protocol::MoveServos;
use heapless::Vec;
use pathfinding::{Map, NavConfig, NavOrder, NavStatus, Navigator, PlanError, Planner, Point};

/// Actions a table holds.
pub const MAX_ACTIONS: usize = 32;
/// Events one tick reports at most.
pub const MAX_EVENTS: usize = 8;

/// The selection's weights: value = cost(mm) × `k_distance` + points × `k_points` +
/// priority × `k_priority`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Weights {
    /// Per mm of A* path; negative.
    pub k_distance: i32,
    /// Per point.
    pub k_points: i32,
    /// Per unit of priority.
    pub k_priority: i32,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            k_distance: -1,
            k_points: 100,
            k_priority: 200,
        }
    }
}

/// Strategy settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// This robot.
    pub robot: Robot,
    /// The team colour.
    pub colour: Colour,
    /// Selection weights.
    pub weights: Weights,
    /// A `Go` step that has not arrived after this long fails (the robot is stuck), ms.
    pub move_timeout_ms: u32,
    /// The navigator's settings.
    pub nav: NavConfig,
}

impl Config {
    /// Defaults for `robot` playing `colour`.
    pub fn new(robot: Robot, colour: Colour) -> Config {
        Config {
            robot,
            colour,
            weights: Weights::default(),
            move_timeout_ms: 12_000,
            nav: NavConfig::default(),
        }
    }
}

/// An order for the other boards.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Order {
    /// `Goto(x, y)` to the motion board.
    Goto(Point),
    /// `Stop` to the motion board.
    Stop,
    /// `MoveServos`, broadcast.
    Servos(MoveServos),
}

/// Why an action stopped before its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Interruption {
    /// The navigator found no path (or the target became invalid).
    NoPath(PlanError),
    /// The move did not arrive in time (blocked by an opponent, or stuck).
    Timeout,
    /// The match ended.
    MatchEnd,
}

/// What happened during a tick, for the match log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Event {
    /// An action was chosen.
    Selected {
        /// Its index.
        action: u8,
        /// Its value.
        value: i32,
        /// A* cost to its start point, mm.
        cost_mm: u32,
        /// The step it resumes at.
        step: u8,
    },
    /// A step completed.
    StepDone {
        /// The action.
        action: u8,
        /// The completed step.
        step: u8,
    },
    /// An action was done and scored.
    Done {
        /// The action.
        action: u8,
        /// Its points.
        points: u16,
    },
    /// An action was interrupted: back to waiting, not before `retry_ms`.
    Interrupted {
        /// The action.
        action: u8,
        /// At which step.
        step: u8,
        /// Why.
        why: Interruption,
        /// Earliest retry.
        retry_ms: u32,
    },
    /// Nothing to select (all done, out of their windows, unreachable).
    NothingToDo,
    /// The match is over.
    MatchEnd {
        /// Points scored.
        score: u16,
    },
}

/// What the executor is doing within the current step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Exec {
    /// About to start the step.
    Enter,
    /// Driving (since this time).
    Driving(u32),
    /// Waiting until this time.
    Until(u32),
}

/// One tick's output.
#[derive(Debug, Default)]
pub struct TickOut {
    /// Orders to send, in order.
    pub orders: Vec<Order, 4>,
    /// Events for the log.
    pub events: Vec<Event, MAX_EVENTS>,
}

impl TickOut {
    fn event(&mut self, e: Event) {
        // A full event list drops the rest: logs only.
        let _ = self.events.push(e);
    }
    fn order(&mut self, o: Order) {
        let _ = self.orders.push(o);
    }
}

/// The strategy: the action table, the selection rule, the executor and the navigator.
pub struct Strategy {
    config: Config,
    actions: Vec<Action, MAX_ACTIONS>,
    current: Option<u8>,
    exec: Exec,
    nav: Navigator,
    score: u16,
    ended: bool,
    nothing_logged: bool,
}

impl Strategy {
    /// Builds the strategy over `defs` (checked again here for tables built at run time).
    /// Actions the robot may not perform start `Impossible`.
    pub fn new(defs: &'static [ActionDef], config: Config) -> Result<Strategy, TableError> {
        check_table(defs)?;
        if defs.len() > MAX_ACTIONS {
            return Err(TableError::TooManyActions(defs.len()));
        }
        let mut actions = Vec::new();
        for d in defs {
            let mut a = Action::new(d);
            if !d.robots.includes(config.robot) {
                a.state = ActionState::Impossible;
            }
            // Capacity checked above.
            let _ = actions.push(a);
        }
        Ok(Strategy {
            config,
            actions,
            current: None,
            exec: Exec::Enter,
            nav: Navigator::new(config.nav),
            score: 0,
            ended: false,
            nothing_logged: false,
        })
    }

    /// Marks actions whose start point can never be reached on `map` (inside an obstacle or
    /// off the table: a permanent error) `Impossible`, returning how many. Call it once at
    /// the start of the match; a start point unreachable only for now (an opponent) stays
    /// waiting and is skipped by the selection.
    pub fn check_start_points(&mut self, map: &Map) -> usize {
        let mut n = 0;
        for a in &mut self.actions {
            let p = self.config.colour.apply(a.def.start);
            if a.state != ActionState::Impossible && map.blocker_at(p).is_some() {
                // An opponent cannot be on the map before the start: the blocker is static.
                a.state = ActionState::Impossible;
                n += 1;
            }
        }
        n
    }

    /// The actions, in table order.
    pub fn actions(&self) -> &[Action] {
        &self.actions
    }

    /// The action being performed.
    pub fn current(&self) -> Option<u8> {
        self.current
    }

    /// Points scored so far.
    pub fn score(&self) -> u16 {
        self.score
    }

    /// The navigator (its goal and segment, for displays).
    pub fn navigator(&self) -> &Navigator {
        &self.nav
    }

    /// The other robot reports an action's state and step (XBee sharing). An action it takes
    /// becomes `InProgressByOther` here; one it finishes, `Done`.
    pub fn remote_update(&mut self, action: u8, state: ActionState, step: u8) {
        if Some(action) == self.current {
            return; // ours: the other robot learns it from us
        }
        if let Some(a) = self.actions.get_mut(usize::from(action)) {
            a.state = match state {
                ActionState::InProgress => ActionState::InProgressByOther,
                s => s,
            };
            a.step = step;
        }
    }

    /// The seed's `Choose_Best_Action`: among available actions this robot may do, price
    /// each by A* (one flood from the robot prices them all), skip the unreachable, and return
    /// the best value (first in table order on a tie) with its cost.
    pub fn select<const N: usize>(
        &mut self,
        now_ms: u32,
        pose: Point,
        map: &Map,
        planner: &mut Planner<N>,
    ) -> Option<(u8, i32, u32)> {
        if planner.flood(map, pose).is_err() {
            return None;
        }
        let w = self.config.weights;
        let mut best: Option<(u8, i32, u32)> = None;
        for (i, a) in self.actions.iter_mut().enumerate() {
            a.cost_mm = None;
            if !a.available(now_ms) || !a.def.robots.includes(self.config.robot) {
                continue;
            }
            let Some(cost) = planner.cost_to(map, self.config.colour.apply(a.def.start)) else {
                continue; // unreachable: skip
            };
            let cost_mm = cost.div_ceil(10);
            a.cost_mm = Some(cost_mm);
            let value = (cost_mm as i32).saturating_mul(w.k_distance)
                + i32::from(a.def.points) * w.k_points
                + i32::from(a.def.priority) * w.k_priority;
            if best.is_none_or(|(_, v, _)| value > v) {
                best = Some((i as u8, value, cost_mm));
            }
        }
        best
    }

    /// One 100 ms tick of the match at `now_ms` (since the start jack), with the robot at
    /// `pose` and the map's opponents up to date.
    pub fn tick<const N: usize>(
        &mut self,
        now_ms: u32,
        pose: Point,
        map: &Map,
        planner: &mut Planner<N>,
    ) -> TickOut {
        let mut out = TickOut::default();
        if self.ended {
            return out;
        }
        if now_ms >= MATCH_MS {
            if let Some(o) = self.nav.cancel() {
                out.order(convert(o));
            }
            if let Some(i) = self.current.take() {
                let a = &mut self.actions[usize::from(i)];
                a.state = ActionState::Waiting;
                out.event(Event::Interrupted {
                    action: i,
                    step: a.step,
                    why: Interruption::MatchEnd,
                    retry_ms: MATCH_MS,
                });
            }
            self.ended = true;
            out.event(Event::MatchEnd { score: self.score });
            return out;
        }
        // Steps that complete at once chain within the tick (the seed's fall-through); a
        // bound keeps a tick short.
        for _ in 0..MAX_EVENTS {
            let Some(i) = self.current else {
                match self.select(now_ms, pose, map, planner) {
                    Some((i, value, cost_mm)) => {
                        self.nothing_logged = false;
                        let a = &mut self.actions[usize::from(i)];
                        a.state = ActionState::InProgress;
                        self.current = Some(i);
                        self.exec = Exec::Enter;
                        out.event(Event::Selected {
                            action: i,
                            value,
                            cost_mm,
                            step: a.step,
                        });
                        // One search per tick: the selection's flood here, the first plan at
                        // the next tick, so that the worst tick is one search (the IA image's
                        // 2 ms budget), not a flood and an A* back to back.
                        return out;
                    }
                    None => {
                        if !self.nothing_logged {
                            self.nothing_logged = true;
                            out.event(Event::NothingToDo);
                        }
                        return out;
                    }
                }
            };
            if !self.run_step(i, now_ms, pose, map, planner, &mut out) {
                return out;
            }
        }
        out
    }

    /// Advances the current action; returns whether to go on within this tick.
    fn run_step<const N: usize>(
        &mut self,
        i: u8,
        now_ms: u32,
        pose: Point,
        map: &Map,
        planner: &mut Planner<N>,
        out: &mut TickOut,
    ) -> bool {
        let a = self.actions[usize::from(i)];
        let Some(&step) = a.def.steps.get(usize::from(a.step)) else {
            self.finish(i, out);
            return true;
        };
        match (step, self.exec) {
            (Step::Go(p), Exec::Enter) => {
                self.nav.go(self.config.colour.apply(p));
                self.exec = Exec::Driving(now_ms);
                self.drive(i, now_ms, pose, map, planner, out)
            }
            (Step::Go(_), Exec::Driving(_)) => self.drive(i, now_ms, pose, map, planner, out),
            (Step::Servos { time_ms, servos }, Exec::Enter) => {
                // Checked by `check_table`.
                if let Ok(m) = MoveServos::new(time_ms, servos) {
                    out.order(Order::Servos(m));
                }
                self.exec = Exec::Until(now_ms + u32::from(time_ms));
                false
            }
            (Step::Wait(ms), Exec::Enter) => {
                self.exec = Exec::Until(now_ms + u32::from(ms));
                false
            }
            (_, Exec::Until(t)) => {
                if now_ms >= t {
                    self.step_done(i, out);
                    true
                } else {
                    false
                }
            }
            (_, Exec::Driving(_)) => {
                // Cannot happen: only `Go` drives. Restart the step.
                self.exec = Exec::Enter;
                true
            }
        }
    }

    fn drive<const N: usize>(
        &mut self,
        i: u8,
        now_ms: u32,
        pose: Point,
        map: &Map,
        planner: &mut Planner<N>,
        out: &mut TickOut,
    ) -> bool {
        let since = match self.exec {
            Exec::Driving(t) => t,
            _ => now_ms,
        };
        if now_ms.saturating_sub(since) > self.config.move_timeout_ms {
            if let Some(o) = self.nav.cancel() {
                out.order(convert(o));
            }
            self.interrupt(i, now_ms, Interruption::Timeout, out);
            return true;
        }
        let t = self.nav.tick(map, planner, pose);
        if let Some(o) = t.order {
            out.order(convert(o));
        }
        match t.status {
            NavStatus::Arrived => {
                self.step_done(i, out);
                true
            }
            NavStatus::Failed(e) => {
                self.interrupt(i, now_ms, Interruption::NoPath(e), out);
                true
            }
            _ => false,
        }
    }

    fn step_done(&mut self, i: u8, out: &mut TickOut) {
        let a = &mut self.actions[usize::from(i)];
        out.event(Event::StepDone {
            action: i,
            step: a.step,
        });
        a.step = a.step.saturating_add(1);
        self.exec = Exec::Enter;
        if usize::from(a.step) >= a.def.steps.len() {
            self.finish(i, out);
        }
    }

    fn finish(&mut self, i: u8, out: &mut TickOut) {
        let a = &mut self.actions[usize::from(i)];
        a.state = ActionState::Done;
        self.score = self.score.saturating_add(a.def.points);
        self.current = None;
        self.exec = Exec::Enter;
        out.event(Event::Done {
            action: i,
            points: a.def.points,
        });
    }

    /// The seed's failure path: back to waiting, not before 5 s, resuming at the same step.
    fn interrupt(&mut self, i: u8, now_ms: u32, why: Interruption, out: &mut TickOut) {
        let a = &mut self.actions[usize::from(i)];
        a.state = ActionState::Waiting;
        a.earliest_ms = now_ms + RETRY_DELAY_MS;
        self.current = None;
        self.exec = Exec::Enter;
        out.event(Event::Interrupted {
            action: i,
            step: a.step,
            why,
            retry_ms: a.earliest_ms,
        });
    }
}

fn convert(o: NavOrder) -> Order {
    match o {
        NavOrder::Goto(p) => Order::Goto(p),
        NavOrder::Stop => Order::Stop,
    }
}
