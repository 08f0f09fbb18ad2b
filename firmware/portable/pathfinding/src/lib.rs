//! # IA path finding
//!
//! The IA board's path finder, `no_std` and allocation-free, as the seed describes it:
//!
//! - [`Map`]: the 3000 × 2000 mm table as a grid of 50 mm or 100 mm cells
//!   ([`Resolution`]). Static obstacles are rectangles inflated by the robot's radius and kept
//!   **both** as blocked cells (a cell is blocked when its square overlaps an inflated
//!   rectangle) and as **contour segments** (the inflated rectangles' edges). Opponents are
//!   discs that block cells ([`Map::set_opponents`]).
//! - [`Planner`]: A* on that grid, 8-connected, straight step = cell, diagonal = cell × √2
//!   (integer tenths of a millimetre: 500/707 and 1000/1414), an octile heuristic and an
//!   exact bucket queue (optimal costs; see the `astar` module's doc), no corner cutting (a
//!   diagonal needs both straight neighbours free). Then the seed's
//!   **simplification**: from the last node, walk back toward the robot until the segment
//!   robot → node crosses no contour and comes within reach of no opponent; only that next
//!   waypoint is produced ([`Plan::next`]). [`Planner::route`] applies the rule from each
//!   waypoint in turn to show the whole simplified route.
//! - [`Navigator`]: the re-planning policy (every 100 ms; stop and re-plan when an opponent
//!   blocks the current segment; keep the segment when an obstacle vanishes and re-plan at the
//!   waypoint).
//! - [`table2015`]: the real 2015 table.
//!
//! ## Bad input
//! - Target off the table: [`PlanError::TargetOffTable`]; inside an inflated obstacle:
//!   [`PlanError::TargetInObstacle`]; within reach of an opponent:
//!   [`PlanError::TargetAtOpponent`]; start off the table: [`PlanError::StartOffTable`].
//! - Start inside an inflated obstacle or next to an opponent (the robot was pushed): the
//!   search starts from the nearest free cell within twice the robot's radius and the plan is
//!   flagged [`Plan::escape`]; its next waypoint is that cell, reached straight. With no free
//!   cell in reach: [`PlanError::StartBlocked`].
//! - No path: [`PlanError::NoPath`], for the caller.
//! - Too many obstacles or opponents, a radius outside 1..=500 mm: [`MapError`].
#![no_std]
#![deny(missing_docs)]

mod astar;
pub mod geom;
mod map;
mod nav;
pub mod table2015;

pub use astar::{PathBack, Plan, Planner, Planner100, Planner50};
pub use geom::{Circle, Point, Rect, Segment};
pub use map::{Blocker, Cell, Map, Resolution, MAX_CELLS, TABLE_X_MM, TABLE_Y_MM};
pub use nav::{NavConfig, NavEvent, NavOrder, NavStatus, NavTick, Navigator};

use core::fmt;

/// Static obstacles a map holds, the four borders included.
pub const MAX_OBSTACLES: usize = 24;
/// Opponents (moving obstacles) a map holds.
pub const MAX_OPPONENTS: usize = 4;

/// A map that cannot be built as asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MapError {
    /// More than [`MAX_OBSTACLES`] static obstacles.
    TooManyObstacles,
    /// More than [`MAX_OPPONENTS`] opponents.
    TooManyOpponents,
    /// A robot radius outside 1..=500 mm.
    BadRadius(i32),
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapError::TooManyObstacles => {
                write!(
                    f,
                    "more than {MAX_OBSTACLES} static obstacles (borders included)"
                )
            }
            MapError::TooManyOpponents => write!(f, "more than {MAX_OPPONENTS} opponents"),
            MapError::BadRadius(r) => write!(f, "robot radius {r} mm is outside 1..=500 mm"),
        }
    }
}

impl core::error::Error for MapError {}

/// Why no plan could be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PlanError {
    /// The target is off the table.
    TargetOffTable(Point),
    /// The target is within the robot's radius of static obstacle `n` (map index).
    TargetInObstacle(Point, u8),
    /// The target is within reach of opponent `n`.
    TargetAtOpponent(Point, u8),
    /// The robot's position is off the table.
    StartOffTable(Point),
    /// The robot is blocked in and no free cell is within twice its radius.
    StartBlocked(Point),
    /// No path between the two.
    NoPath {
        /// Robot position.
        from: Point,
        /// Target.
        to: Point,
    },
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::TargetOffTable(p) => {
                write!(
                    f,
                    "target ({}, {}) mm is off the 3000 x 2000 mm table",
                    p.x, p.y
                )
            }
            PlanError::TargetInObstacle(p, i) => write!(
                f,
                "target ({}, {}) mm is within the robot's radius of obstacle {i}",
                p.x, p.y
            ),
            PlanError::TargetAtOpponent(p, i) => {
                write!(
                    f,
                    "target ({}, {}) mm is within reach of opponent {i}",
                    p.x, p.y
                )
            }
            PlanError::StartOffTable(p) => {
                write!(f, "robot position ({}, {}) mm is off the table", p.x, p.y)
            }
            PlanError::StartBlocked(p) => write!(
                f,
                "robot at ({}, {}) mm is blocked in: no free cell within twice its radius",
                p.x, p.y
            ),
            PlanError::NoPath { from, to } => write!(
                f,
                "no path from ({}, {}) to ({}, {}) mm",
                from.x, from.y, to.x, to.y
            ),
        }
    }
}

impl core::error::Error for PlanError {}
