//! The table as the planner sees it: a grid of square cells over 3000 × 2000 mm, static
//! obstacles (rectangles, inflated by the robot's radius, kept both as blocked cells and as
//! contour segments) and moving obstacles (opponents: discs that block cells).
//!
//! The grid's edge cells are always blocked: the borders are obstacles just outside the table,
//! inflated by the robot's radius (≥ 1 mm), so they overlap every edge cell's square. Every
//! free cell therefore has its 8 neighbours on the grid (the planner relies on it).
//!
//! Blocking is conservative: a cell is blocked when its square overlaps an inflated rectangle's
//! interior, or comes closer to an opponent's centre than the opponent's reach. So a grid step
//! between two free cells (straight, or diagonal with both straight neighbours free) never
//! enters an inflated obstacle, however thin the obstacle.
use crate::geom::{Circle, Point, Rect, Segment};
use crate::{MapError, MAX_OBSTACLES, MAX_OPPONENTS};
use heapless::Vec;

/// Table length along X, in mm.
pub const TABLE_X_MM: i32 = 3000;
/// Table width along Y, in mm.
pub const TABLE_Y_MM: i32 = 2000;
/// Cells of the finest grid (50 mm): 60 × 40.
pub const MAX_CELLS: usize = 60 * 40;
/// Words of a cell bit set, plus one so that [`Bits::get32`] may read the word after a bit.
const WORDS: usize = MAX_CELLS.div_ceil(32) + 1;

/// Cell size of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Resolution {
    /// 50 mm cells: 60 × 40 = 2400 cells.
    Mm50,
    /// 100 mm cells: 30 × 20 = 600 cells.
    Mm100,
}

impl Resolution {
    /// Cell side in mm.
    pub const fn cell_mm(self) -> i32 {
        match self {
            Resolution::Mm50 => 50,
            Resolution::Mm100 => 100,
        }
    }

    /// Cells along X.
    pub const fn width(self) -> u16 {
        (TABLE_X_MM / self.cell_mm()) as u16
    }

    /// Cells along Y.
    pub const fn height(self) -> u16 {
        (TABLE_Y_MM / self.cell_mm()) as u16
    }

    /// Number of cells.
    pub const fn cells(self) -> usize {
        self.width() as usize * self.height() as usize
    }

    /// Cost of a straight step, in tenths of a millimetre.
    pub const fn straight_cost(self) -> u32 {
        self.cell_mm() as u32 * 10
    }

    /// Cost of a diagonal step, in tenths of a millimetre: `cell × √2`, rounded
    /// (707.1 → 707 for 50 mm, 1414.2 → 1414 for 100 mm).
    pub const fn diagonal_cost(self) -> u32 {
        match self {
            Resolution::Mm50 => 707,
            Resolution::Mm100 => 1414,
        }
    }
}

/// A grid cell, `x + y × width` on its grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Cell {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
}

/// A fixed-size bit set over the cells.
#[derive(Clone, PartialEq, Eq)]
pub(crate) struct Bits([u32; WORDS]);

impl Bits {
    const EMPTY: Bits = Bits([0; WORDS]);
    #[inline(always)]
    pub(crate) fn get(&self, i: usize) -> bool {
        self.0[i >> 5] & (1 << (i & 31)) != 0
    }
    /// Bits `i` to `i + 31` as bits 0 to 31 (those past the last cell read as the pad word's
    /// or the last word's high bits: only the cells' are meaningful).
    #[inline(always)]
    fn get32(&self, i: usize) -> u32 {
        let (w, o) = (i >> 5, (i & 31) as u32);
        // `<< 1 << (31 - o)`: the next word's low bits, with no shift by 32 when `o` is 0.
        (self.0[w] >> o) | (self.0[w + 1] << 1 << (31 - o))
    }
    #[inline(always)]
    fn set(&mut self, i: usize) {
        self.0[i >> 5] |= 1 << (i & 31);
    }
}

/// Why a point is not a place the robot's centre may be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Blocker {
    /// Outside the table.
    OffTable,
    /// Within the robot's radius of static obstacle number `n` (index in the map).
    Obstacle(u8),
    /// Within reach of opponent number `n`.
    Opponent(u8),
}

/// The planner's view of the table.
#[derive(Clone)]
pub struct Map {
    resolution: Resolution,
    robot_radius: i32,
    /// Static obstacles, already inflated by the robot's radius (their contours).
    obstacles: Vec<Rect, MAX_OBSTACLES>,
    /// Opponents, radius already grown by the robot's radius.
    opponents: Vec<Circle, MAX_OPPONENTS>,
    static_blocked: Bits,
    blocked: Bits,
    /// The moves the planner may make from each cell (bit `k`: step `DX[k]`, `DY[k]`), derived
    /// from `blocked`: none from a blocked cell; from a free one, a step to a free cell, and a
    /// diagonal only with both straight neighbours free (no corner cutting).
    moves: [u8; MAX_CELLS],
}

/// Neighbour offsets of the planner's moves: 4 straight moves then 4 diagonal ones.
pub(crate) const DX: [i32; 8] = [1, -1, 0, 0, 1, -1, 1, -1];
/// See [`DX`].
pub(crate) const DY: [i32; 8] = [0, 0, 1, -1, 1, 1, -1, -1];

/// Moves allowed from a free cell by its 3 × 3 block: bit `(dy + 1) × 3 + (dx + 1)` of the
/// index is set when the cell at `(dx, dy)` is blocked; bit `k` of the entry is set when move
/// `k` ([`DX`], [`DY`]) is allowed: its target free and, for a diagonal, both straight
/// neighbours free.
const MOVES: [u8; 512] = {
    let mut t = [0u8; 512];
    let mut block = 0;
    while block < 512 {
        let mut k = 0;
        while k < 8 {
            let (dx, dy) = (DX[k], DY[k]);
            if free(block, dx, dy) && (k < 4 || (free(block, dx, 0) && free(block, 0, dy))) {
                t[block as usize] |= 1 << k;
            }
            k += 1;
        }
        block += 1;
    }
    t
};

/// Whether the cell at `(dx, dy)` of a 3 × 3 block (as [`MOVES`] indexes it) is free.
const fn free(block: i32, dx: i32, dy: i32) -> bool {
    block & (1 << ((dy + 1) * 3 + (dx + 1))) == 0
}

impl Map {
    /// An empty table for a robot of `robot_radius` mm: only the borders, which keep the
    /// robot's centre `robot_radius` away from the table's edges.
    pub fn new(resolution: Resolution, robot_radius: i32) -> Result<Map, MapError> {
        if !(1..=500).contains(&robot_radius) {
            return Err(MapError::BadRadius(robot_radius));
        }
        let mut map = Map {
            resolution,
            robot_radius,
            obstacles: Vec::new(),
            opponents: Vec::new(),
            static_blocked: Bits::EMPTY,
            blocked: Bits::EMPTY,
            moves: [0; MAX_CELLS],
        };
        // The borders are obstacles just outside the table (100 mm thick, as the real walls'
        // footprint does not matter: nothing goes beyond them).
        let (w, h) = (TABLE_X_MM, TABLE_Y_MM);
        for r in [
            Rect::new(-100, -100, 0, h + 100),
            Rect::new(w, -100, w + 100, h + 100),
            Rect::new(-100, -100, w + 100, 0),
            Rect::new(-100, h, w + 100, h + 100),
        ] {
            map.add_obstacle(r)?;
        }
        Ok(map)
    }

    /// Adds a static obstacle (its real footprint; the map inflates it by the robot's radius).
    pub fn add_obstacle(&mut self, footprint: Rect) -> Result<(), MapError> {
        let inflated = footprint.inflate(self.robot_radius);
        self.obstacles
            .push(inflated)
            .map_err(|_| MapError::TooManyObstacles)?;
        for i in 0..self.resolution.cells() {
            let (x0, y0, x1, y1) = self.square(i);
            // The cell's open square meets the rectangle's open interior.
            if x0 < inflated.x1 && inflated.x0 < x1 && y0 < inflated.y1 && inflated.y0 < y1 {
                self.static_blocked.set(i);
            }
        }
        self.rebuild();
        let (w, h) = (self.resolution.width(), self.resolution.height());
        self.update_moves(0, 0, w - 1, h - 1);
        Ok(())
    }

    /// Replaces the moving obstacles: opponents of the given footprint (centre and radius).
    /// Each blocks the cells whose centre is within its radius plus the robot's radius.
    pub fn set_opponents(&mut self, opponents: &[Circle]) -> Result<(), MapError> {
        if opponents.len() > MAX_OPPONENTS {
            return Err(MapError::TooManyOpponents);
        }
        // The cells whose moves the old opponents changed get theirs back below.
        let old: Vec<(u16, u16, u16, u16), MAX_OPPONENTS> =
            self.opponents.iter().map(|o| self.disc_box(o)).collect();
        self.opponents.clear();
        for o in opponents {
            // Capacity checked above.
            let _ = self
                .opponents
                .push(Circle::new(o.centre, o.radius.max(0) + self.robot_radius));
        }
        self.rebuild();
        // A cell's moves depend on its 3 × 3 block: update the opponents' boxes grown by one.
        // Overlapping boxes (an opponent that moved a little) are merged into their union, so
        // no cell is computed twice.
        let (w, h) = (self.resolution.width(), self.resolution.height());
        let mut boxes: Vec<(u16, u16, u16, u16), { 2 * MAX_OPPONENTS }> = Vec::new();
        for (x0, y0, x1, y1) in old
            .into_iter()
            .chain(self.opponents.iter().map(|o| self.disc_box(o)))
        {
            let mut b = (
                x0.saturating_sub(1),
                y0.saturating_sub(1),
                (x1 + 1).min(w - 1),
                (y1 + 1).min(h - 1),
            );
            while let Some(k) = boxes
                .iter()
                .position(|o| o.0 <= b.2 && b.0 <= o.2 && o.1 <= b.3 && b.1 <= o.3)
            {
                let o = boxes.swap_remove(k);
                b = (b.0.min(o.0), b.1.min(o.1), b.2.max(o.2), b.3.max(o.3));
            }
            // At most one box per old and new opponent.
            let _ = boxes.push(b);
        }
        for (x0, y0, x1, y1) in boxes {
            self.update_moves(x0, y0, x1, y1);
        }
        Ok(())
    }

    /// The cells of a disc's bounding box, `(x0, y0, x1, y1)`, clamped to the grid.
    fn disc_box(&self, o: &Circle) -> (u16, u16, u16, u16) {
        let c = self.resolution.cell_mm();
        let (w, h) = (
            i32::from(self.resolution.width()),
            i32::from(self.resolution.height()),
        );
        let cell = |v: i32, n: i32| v.div_euclid(c).clamp(0, n - 1) as u16;
        (
            cell(o.centre.x - o.radius, w),
            cell(o.centre.y - o.radius, h),
            cell(o.centre.x + o.radius, w),
            cell(o.centre.y + o.radius, h),
        )
    }

    /// Recomputes the moves of the cells `x0..=x1` × `y0..=y1` from `blocked`. Edge cells are
    /// left without moves: they are blocked once the borders are in.
    fn update_moves(&mut self, x0: u16, y0: u16, x1: u16, y1: u16) {
        let (w, h) = (self.resolution.width(), self.resolution.height());
        let (x0, x1) = (x0.max(1), x1.min(w - 2));
        let (y0, y1) = (y0.max(1), y1.min(h - 2));
        // 30 columns at a time: with the one on each side, a row's block bits fit in a word.
        let mut c = x0;
        while c <= x1 && y0 <= y1 {
            let last = x1.min(c + 29);
            self.update_moves_30(c, y0, last, y1);
            c = last + 1;
        }
    }

    /// [`update_moves`](Self::update_moves) for interior cells, at most 30 columns.
    fn update_moves_30(&mut self, x0: u16, y0: u16, x1: u16, y1: u16) {
        let wu = usize::from(self.resolution.width());
        let (x0u, n) = (usize::from(x0), usize::from(x1 - x0) + 1);
        for y in usize::from(y0)..=usize::from(y1) {
            // Columns x0 - 1 ..= x1 + 1 of the rows above, at and below: bit j is column
            // x0 - 1 + j.
            let row = |r: usize| self.blocked.get32(r * wu + x0u - 1);
            let (above, here, below) = (row(y - 1), row(y), row(y + 1));
            let first = y * wu + x0u;
            for (j, m) in self.moves[first..first + n].iter_mut().enumerate() {
                *m = if here >> (j + 1) & 1 != 0 {
                    0
                } else {
                    let block = (above >> j & 7) | (here >> j & 7) << 3 | (below >> j & 7) << 6;
                    MOVES[block as usize]
                };
            }
        }
    }

    fn rebuild(&mut self) {
        self.blocked = self.static_blocked.clone();
        if self.opponents.is_empty() {
            return;
        }
        let w = usize::from(self.resolution.width());
        for k in 0..self.opponents.len() {
            let o = self.opponents[k];
            // Only the cells of the disc's bounding box.
            let (x0, y0, x1, y1) = self.disc_box(&o);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let i = usize::from(x) + usize::from(y) * w;
                    // The cell's square comes closer than the radius: then a step between
                    // two free cells never enters the disc.
                    let (x0, y0, x1, y1) = self.square(i);
                    let q = Point::new(o.centre.x.clamp(x0, x1), o.centre.y.clamp(y0, y1));
                    let r = i64::from(o.radius);
                    if q.dist2(o.centre) < r * r {
                        self.blocked.set(i);
                    }
                }
            }
        }
    }

    /// The grid's resolution.
    pub fn resolution(&self) -> Resolution {
        self.resolution
    }

    /// The robot radius the obstacles are inflated by.
    pub fn robot_radius(&self) -> i32 {
        self.robot_radius
    }

    /// The inflated static obstacles (borders first).
    pub fn obstacles(&self) -> &[Rect] {
        &self.obstacles
    }

    /// The opponents, radius grown by the robot's.
    pub fn opponents(&self) -> &[Circle] {
        &self.opponents
    }

    /// Every contour segment of the static obstacles (four per inflated rectangle).
    pub fn contours(&self) -> impl Iterator<Item = Segment> + '_ {
        self.obstacles.iter().flat_map(|r| r.edges())
    }

    /// The cell holding `p`, or `None` off the table (the far edges belong to the last cells).
    pub fn cell_of(&self, p: Point) -> Option<Cell> {
        if !(0..=TABLE_X_MM).contains(&p.x) || !(0..=TABLE_Y_MM).contains(&p.y) {
            return None;
        }
        let c = self.resolution.cell_mm();
        Some(Cell {
            x: ((p.x / c) as u16).min(self.resolution.width() - 1),
            y: ((p.y / c) as u16).min(self.resolution.height() - 1),
        })
    }

    /// The centre of `cell`.
    pub fn centre(&self, cell: Cell) -> Point {
        let c = self.resolution.cell_mm();
        Point::new(i32::from(cell.x) * c + c / 2, i32::from(cell.y) * c + c / 2)
    }

    /// The cell's square, `(x0, y0, x1, y1)` in mm.
    fn square(&self, i: usize) -> (i32, i32, i32, i32) {
        let c = self.resolution.cell_mm();
        let cell = self.cell(i);
        let (x0, y0) = (i32::from(cell.x) * c, i32::from(cell.y) * c);
        (x0, y0, x0 + c, y0 + c)
    }

    pub(crate) fn cell(&self, i: usize) -> Cell {
        let w = usize::from(self.resolution.width());
        Cell {
            x: (i % w) as u16,
            y: (i / w) as u16,
        }
    }

    pub(crate) fn index(&self, cell: Cell) -> usize {
        usize::from(cell.x) + usize::from(cell.y) * usize::from(self.resolution.width())
    }

    /// Whether the cell is blocked (statically or by an opponent). Out of range cells are
    /// blocked.
    pub fn is_blocked(&self, cell: Cell) -> bool {
        if cell.x >= self.resolution.width() || cell.y >= self.resolution.height() {
            return true;
        }
        self.blocked.get(self.index(cell))
    }

    /// Whether the cell is blocked by a static obstacle (ignoring opponents).
    pub fn is_statically_blocked(&self, cell: Cell) -> bool {
        if cell.x >= self.resolution.width() || cell.y >= self.resolution.height() {
            return true;
        }
        self.static_blocked.get(self.index(cell))
    }

    /// The moves the planner may make from cell `i` (see [`MOVES`]); none from a blocked
    /// cell, so every move leads from a free cell to a free cell on the grid.
    #[inline(always)]
    pub(crate) fn moves(&self, i: usize) -> u8 {
        self.moves[i]
    }

    /// What keeps the robot's centre from `p`, if anything.
    pub fn blocker_at(&self, p: Point) -> Option<Blocker> {
        if self.cell_of(p).is_none() {
            return Some(Blocker::OffTable);
        }
        if let Some(i) = self.obstacles.iter().position(|r| r.contains(p)) {
            return Some(Blocker::Obstacle(i as u8));
        }
        if let Some(i) = self.opponents.iter().position(|o| o.contains(p)) {
            return Some(Blocker::Opponent(i as u8));
        }
        None
    }

    /// Whether the robot's centre can travel straight from `a` to `b`: the segment crosses
    /// no static contour and does not close in on an opponent (see
    /// [`segment_hits_opponent`](Self::segment_hits_opponent)).
    pub fn segment_clear(&self, a: Point, b: Point) -> bool {
        let s = Segment::new(a, b);
        !self.obstacles.iter().any(|r| r.segment_hits_contour(&s))
            && !self.segment_hits_opponent(a, b)
    }

    /// Whether the segment comes within reach of an opponent (static contours ignored). When
    /// `a` is already within reach (the opponent came close), the segment is blocked only if
    /// it heads toward the opponent: moving away is how the robot gets out, and the distance
    /// then only grows along the segment.
    pub fn segment_hits_opponent(&self, a: Point, b: Point) -> bool {
        let s = Segment::new(a, b);
        self.opponents.iter().any(|o| {
            if o.contains(a) {
                let dot = (i64::from(b.x) - i64::from(a.x))
                    * (i64::from(o.centre.x) - i64::from(a.x))
                    + (i64::from(b.y) - i64::from(a.y)) * (i64::from(o.centre.y) - i64::from(a.y));
                dot > 0
            } else {
                o.hits(&s)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The moves `set_opponents` updates in place are the ones a map built afresh has, and
    /// agree with `blocked` cell by cell (free target; diagonal only past two free cells).
    #[test]
    fn moves_follow_the_opponents() {
        for res in [Resolution::Mm50, Resolution::Mm100] {
            let mut base = Map::new(res, 150).unwrap();
            base.add_obstacle(Rect::new(900, 700, 1400, 900)).unwrap();
            let sets: [&[Circle]; 6] = [
                &[Circle::new(Point::new(560, 1000), 150)],
                &[
                    Circle::new(Point::new(1000, 600), 100),
                    Circle::new(Point::new(40, 1960), 200),
                ],
                &[],
                &[Circle::new(Point::new(2990, 10), 0)],
                &[Circle::new(Point::new(1400, 900), 1200)],
                &[
                    Circle::new(Point::new(1500, 1000), 300),
                    Circle::new(Point::new(1700, 1100), 20),
                    Circle::new(Point::new(300, 300), 150),
                    Circle::new(Point::new(2500, 1500), 250),
                ],
            ];
            let mut map = base.clone();
            for set in sets {
                map.set_opponents(set).unwrap();
                let mut fresh = base.clone();
                fresh.opponents.clear();
                fresh.set_opponents(set).unwrap();
                assert!(map.moves[..] == fresh.moves[..], "{res:?} {set:?}");
                let (w, h) = (i32::from(res.width()), i32::from(res.height()));
                let free = |x: i32, y: i32| {
                    (0..w).contains(&x)
                        && (0..h).contains(&y)
                        && !map.is_blocked(Cell {
                            x: x as u16,
                            y: y as u16,
                        })
                };
                for y in 0..h {
                    for x in 0..w {
                        let m = map.moves[(x + y * w) as usize];
                        for k in 0..8 {
                            let (dx, dy) = (DX[k], DY[k]);
                            let allowed = free(x, y)
                                && free(x + dx, y + dy)
                                && (k < 4 || (free(x + dx, y) && free(x, y + dy)));
                            assert_eq!(m & (1 << k) != 0, allowed, "{res:?} ({x}, {y}) move {k}");
                        }
                    }
                }
            }
        }
    }
}
