//! The Eurobot / Coupe de France 2015 table ("Robomovies"), in the planner's frame: origin at
//! the corner of the yellow side by the clapperboards, X along the 3000 mm side, Y toward the
//! stairs (the rules' Y axis flipped: `y = 2000 - y_rules`). The yellow side is `x < 1500`;
//! green mirrors `x → 3000 - x`.
//!
//! Fixed obstacles, as footprints (the map inflates them by the robot's radius):
//! - the stairs: x 967..2033, y 1420..2000 (against the far border);
//! - the platform (estrade): x 1200..1800, y 0..100 (against the clapperboards' border);
//! - the two side walls of each start zone: x 0..400 (yellow) and 2600..3000 (green), 22 mm
//!   thick, at y 778..800 and 1200..1222.
//!
//! Game elements (stands, cups, clapperboards) are what the robot goes to: they are not
//! obstacles here. The obstacles' sizes are the 2015 rules' as recalled (the stands' and cups'
//! positions, given in the issue, match the rules with Y flipped, which fixes the frame);
//! check them against the rules' drawing before trusting a path to the millimetre.
use crate::geom::Rect;
use crate::map::{Map, Resolution};
use crate::MapError;

/// The fixed obstacles' footprints.
pub const OBSTACLES: [Rect; 6] = [
    // Stairs.
    Rect::new(967, 1420, 2033, 2000),
    // Platform.
    Rect::new(1200, 0, 1800, 100),
    // Yellow start zone walls.
    Rect::new(0, 778, 400, 800),
    Rect::new(0, 1200, 400, 1222),
    // Green start zone walls.
    Rect::new(2600, 778, 3000, 800),
    Rect::new(2600, 1200, 3000, 1222),
];

/// The 2015 table for a robot of `robot_radius` mm.
pub fn map(resolution: Resolution, robot_radius: i32) -> Result<Map, MapError> {
    let mut map = Map::new(resolution, robot_radius)?;
    for r in OBSTACLES {
        map.add_obstacle(r)?;
    }
    Ok(map)
}

/// The worst A* query on the 50 mm grid: an unreachable target, so the search expands every
/// cell it can reach, and as many cells reachable as an unreachable target allows. The robot
/// (radius 150 mm) is at the green end of the table, the target is at the back of the yellow
/// start zone's corridor (two cells wide between the inflated zone walls) and a small
/// opponent (radius 20 mm, reach 170 mm) at (300, 850) closes the corridor: 1229 of the 1240
/// free cells are expanded. It is the worst of a scan of unreachable queries (one opponent of
/// radius 0 to 150 mm on every 50 mm point, four starts, five targets); no search expands
/// more than the free cells (1240, what a flood does). Among reachable targets, the worst
/// `tests/worst_case.rs` samples expands far fewer cells.
pub const WORST_50MM: WorstQuery = WorstQuery {
    from: crate::Point::new(2800, 200),
    to: crate::Point::new(200, 1000),
    opponent: crate::Circle::new(crate::Point::new(300, 850), 20),
};

/// A benchmark query: robot position, target, one opponent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorstQuery {
    /// Robot position.
    pub from: crate::Point,
    /// Target.
    pub to: crate::Point,
    /// The opponent.
    pub opponent: crate::Circle,
}
