//! The seed's re-planning policy, as a state machine the IA's path task calls every 100 ms.
//!
//! - Every tick the planner runs (A* from the robot's pose to the goal).
//! - No current segment (a new goal, or after a stop): drive to the plan's next waypoint.
//! - The current segment (robot → waypoint) is blocked by an opponent: **stop**; the next
//!   tick plans around it.
//! - The current segment is clear: **keep it**, even when A* now prefers another way (an
//!   obstacle that vanished): no oscillation between two routes. At the waypoint, take the
//!   new plan's next waypoint.
//! - No path (or an invalid target) for [`NavConfig::patience`] ticks in a row while stopped
//!   or at a waypoint: the move fails with the planner's error, for the caller (the
//!   strategy) to decide.
use crate::astar::Planner;
use crate::geom::Point;
use crate::map::Map;
use crate::PlanError;

/// Navigator settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NavConfig {
    /// Distance at which a waypoint (or the goal) counts as reached, mm.
    pub arrive_mm: i32,
    /// Consecutive failed plans before the move fails.
    pub patience: u8,
}

impl Default for NavConfig {
    fn default() -> Self {
        NavConfig {
            arrive_mm: 15,
            patience: 3,
        }
    }
}

/// What the navigator tells the motion board this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NavOrder {
    /// Send `Goto(x, y)`.
    Goto(Point),
    /// Send `Stop`.
    Stop,
}

/// Where the move stands after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NavStatus {
    /// No goal.
    Idle,
    /// Driving the segment toward this waypoint.
    Driving(Point),
    /// Stopped (blocked segment, or waiting for a path).
    Stopped,
    /// At the goal.
    Arrived,
    /// The move failed: no path for `patience` ticks, or an invalid target.
    Failed(PlanError),
}

/// One tick's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NavTick {
    /// Order to send now, if any.
    pub order: Option<NavOrder>,
    /// The state after this tick.
    pub status: NavStatus,
    /// Why the segment was dropped this tick, if it was.
    pub event: Option<NavEvent>,
}

/// Notable events, for logs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NavEvent {
    /// An opponent came onto the current segment: stopped.
    SegmentBlocked,
    /// Reached a waypoint: took the next one.
    WaypointReached,
    /// The plan now differs from the current segment, which is kept (it is still clear).
    KeptSegment,
}

/// The re-planning state machine.
#[derive(Debug, Clone)]
pub struct Navigator {
    config: NavConfig,
    goal: Option<Point>,
    segment: Option<Point>,
    failures: u8,
    status: NavStatus,
    replans: u32,
}

impl Navigator {
    /// An idle navigator.
    pub const fn new(config: NavConfig) -> Navigator {
        Navigator {
            config,
            goal: None,
            segment: None,
            failures: 0,
            status: NavStatus::Idle,
            replans: 0,
        }
    }

    /// Starts a move to `goal` (the next tick plans it).
    pub fn go(&mut self, goal: Point) {
        self.goal = Some(goal);
        self.segment = None;
        self.failures = 0;
        self.status = NavStatus::Stopped;
    }

    /// Abandons the move; returns the order to stop if the robot was driving.
    pub fn cancel(&mut self) -> Option<NavOrder> {
        let driving = self.segment.is_some();
        self.goal = None;
        self.segment = None;
        self.status = NavStatus::Idle;
        driving.then_some(NavOrder::Stop)
    }

    /// The state after the last tick.
    pub fn status(&self) -> NavStatus {
        self.status
    }

    /// The goal of the current move.
    pub fn goal(&self) -> Option<Point> {
        self.goal
    }

    /// The waypoint of the segment being driven.
    pub fn segment(&self) -> Option<Point> {
        self.segment
    }

    /// Plans computed since creation.
    pub fn replans(&self) -> u32 {
        self.replans
    }

    /// One 100 ms tick: plan from `pose`, decide.
    pub fn tick<const N: usize>(
        &mut self,
        map: &Map,
        planner: &mut Planner<N>,
        pose: Point,
    ) -> NavTick {
        let Some(goal) = self.goal else {
            return self.out(None, NavStatus::Idle, None);
        };
        let near = |a: Point, b: Point, tol: i32| a.dist2(b) <= i64::from(tol) * i64::from(tol);
        if near(pose, goal, self.config.arrive_mm) {
            self.goal = None;
            self.segment = None;
            return self.out(None, NavStatus::Arrived, None);
        }
        self.replans += 1;
        let plan = planner.plan(map, pose, goal);
        if let Some(wp) = self.segment {
            if map.segment_hits_opponent(pose, wp) {
                self.segment = None;
                return self.out(
                    Some(NavOrder::Stop),
                    NavStatus::Stopped,
                    Some(NavEvent::SegmentBlocked),
                );
            }
            if !near(pose, wp, self.config.arrive_mm) {
                // Keep the segment, whatever the plan says now.
                let event = match plan {
                    Ok(p) if p.next != wp => Some(NavEvent::KeptSegment),
                    _ => None,
                };
                return self.out(None, NavStatus::Driving(wp), event);
            }
            // At the waypoint: take the new plan below.
            self.segment = None;
            return match plan {
                Ok(p) => {
                    self.failures = 0;
                    self.segment = Some(p.next);
                    self.out(
                        Some(NavOrder::Goto(p.next)),
                        NavStatus::Driving(p.next),
                        Some(NavEvent::WaypointReached),
                    )
                }
                Err(e) => self.fail(e),
            };
        }
        match plan {
            Ok(p) => {
                self.failures = 0;
                self.segment = Some(p.next);
                self.out(
                    Some(NavOrder::Goto(p.next)),
                    NavStatus::Driving(p.next),
                    None,
                )
            }
            Err(e) => self.fail(e),
        }
    }

    fn fail(&mut self, e: PlanError) -> NavTick {
        self.failures = self.failures.saturating_add(1);
        // An invalid target never becomes valid by waiting... unless an opponent sits on it.
        let permanent = matches!(
            e,
            PlanError::TargetOffTable(_) | PlanError::TargetInObstacle(..)
        );
        if permanent || self.failures >= self.config.patience {
            self.goal = None;
            return self.out(None, NavStatus::Failed(e), None);
        }
        self.out(None, NavStatus::Stopped, None)
    }

    fn out(
        &mut self,
        order: Option<NavOrder>,
        status: NavStatus,
        event: Option<NavEvent>,
    ) -> NavTick {
        self.status = status;
        NavTick {
            order,
            status,
            event,
        }
    }
}
