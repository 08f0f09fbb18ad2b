//! Grid A* (8-connected, no corner cutting, integer step costs) on a bucket queue, and the
//! seed's next-waypoint simplification.
//!
//! ## The queue: exact buckets, no heap
//! A* with a consistent heuristic `h` is Dijkstra on the reduced costs
//! `c'(u, v) = c(u, v) - h(u) + h(v)`. When every reduced cost is at least `W`, Dijkstra may
//! keep its open cells in buckets of width `W` on the key `f = g + h` and take them from the
//! lowest non-empty bucket **in any order**: two cells of one bucket differ by less than `W`,
//! so neither can lower the other, and cells not yet reached get keys of at least the bucket's
//! end; every cell a bucket gives up has its final cost (Dinitz's observation on Dial's
//! algorithm). The costs are exact integers (tenths of a millimetre), so the search is exactly
//! optimal, not approximately: it returns the cost a binary heap would.
//!
//! The heuristic is an octile distance with steps `s' = s - W` and `d'` between `s'` and
//! `d - W` (`s`, `d`: the grid's straight and diagonal costs): the exact distance on an empty
//! grid with those steps (`s' ≤ d' ≤ 2 s'`), so it satisfies the triangle inequality, and each
//! move costs at least `W` more than the heuristic credits it: `c' ≥ W`. `W` is a power of two
//! (a shift, not a division): 64 on the 50 mm grid, 128 on the 100 mm grid. `d'` is
//! `s' + 13/16 (d - s)` rather than the strongest `d - W`: the full diagonal step makes the
//! worst search re-label twice as many cells (518 against 249 decrease-keys over the 1229
//! cells of `table2015::WORST_50MM`) for 6 % fewer expansions on typical queries; steps 436 /
//! 604 of 500 / 707 on the 50 mm grid, 872 / 1208 of 1000 / 1414 on the 100 mm grid. A
//! pushed cell's key is at most `d + d' + W - 1 < 2d` beyond the popped one's bucket start,
//! 22 buckets; a ring of 32 buckets with an occupancy word (`rotate_right` +
//! `trailing_zeros` finds the next) holds the open set. A flood (no goal) has `h = 0` and
//! `c' ≥ s ≥ W`.
//!
//! Each bucket is a doubly linked list threaded through the cells (`next`, `prev`): push,
//! pop and decrease-key are O(1). Within a bucket the last pushed cell comes out first.
//!
//! ## The expansion
//! The map keeps, for every cell, the moves the planner may make from it (a byte: free target,
//! and for a diagonal both straight neighbours free; none from a blocked cell), updated when
//! obstacles or opponents change, so an expansion reads one byte instead of testing its
//! neighbours. The grid's edge cells are always blocked (the map's borders, see
//! [`crate::map`]), so a cell with moves has its 3 × 3 block on the grid: the block's costs
//! and parents are one window of each array, one bounds check for the 8 moves, each move at a
//! constant offset. A cell's cost is final once popped, so "closed" needs no mark: its cost
//! can never be lowered again.
//!
//! All working memory is inside [`Planner`], sized by `N` cells at compile time (`const fn
//! new`, so the firmware keeps it in a `static`): 9 bytes a cell (cost `u32`, parent
//! direction `u8`, list links `u16` × 2), 21.6 KB for the 50 mm grid.
use crate::geom::Point;
use crate::map::{Blocker, Cell, Map, Resolution, DX, DY};
use crate::PlanError;

/// `g` marker: never reached by the current search.
const UNSEEN: u32 = u32::MAX;
/// `parent` marker: the search's start.
const ROOT: u8 = u8::MAX;
/// `next` / bucket head marker: end of a list.
const NIL: u16 = u16::MAX;
/// `prev` of a bucket's first cell: `HEAD | bucket`.
const HEAD: u16 = 0x8000;
/// Buckets in the ring (the occupancy word's bits).
const BUCKETS: usize = 32;

/// Bucket width of the queue, as a shift: the largest power of two `W` with `W ≤ 2s - d` (so
/// the heuristic steps `s - W`, `d - W` keep `d - W ≤ 2 (s - W)`), at most `s / 4` (so the
/// heuristic stays strong) and such that the keys of the open set span fewer buckets than the
/// ring holds.
const fn bucket_shift(res: Resolution) -> u32 {
    let (s, d) = (res.straight_cost(), res.diagonal_cost());
    let mut shift = 0;
    while (2 << shift) <= 2 * s - d && (2 << shift) <= s / 4 {
        shift += 1;
    }
    // Open keys lie within `d + (d - W) + W - 1` of the lowest bucket's start.
    assert!(((2 * d - 1) >> shift) < BUCKETS as u32 - 1);
    shift
}

/// A planning answer: where to drive now, and what the whole grid path costs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Plan {
    /// The next waypoint (the only one the seed computes): the farthest node of the path,
    /// walking back from the target, that the robot reaches in a straight line crossing no
    /// contour and no opponent. The target itself when it is in sight.
    pub next: Point,
    /// Cost of the grid path, start cell to target cell, in tenths of a millimetre.
    pub cost: u32,
    /// Grid steps of that path.
    pub steps: u16,
    /// The robot stands where its centre may not be (it was pushed into an inflated
    /// obstacle, or an opponent came close): `next` is the nearest free cell, reached
    /// straight, crossing the contour outward.
    pub escape: bool,
    /// The search's start cell (the robot's, or the nearest free one when escaping).
    pub start: Cell,
    /// The search's goal cell.
    pub goal: Cell,
    /// Cells the search expanded.
    pub expanded: u16,
}

impl Plan {
    /// Grid path cost in millimetres (rounded).
    pub fn cost_mm(&self) -> u32 {
        self.cost.div_ceil(10)
    }
}

/// What the last search computed, for [`Planner::cost_to`] and [`Planner::path_back`].
/// `repr(u8)`: `Nothing` is discriminant 0, so an all-zero planner is a new one
/// ([`Planner::init_zeroed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum Searched {
    Nothing,
    Path { goal: u16 },
    Flood,
}

/// A* working memory for up to `N` cells (use [`Planner50`] or [`Planner100`]).
/// `repr(C)`, all integers and a `repr(u8)` state: all-zero bytes are [`Planner::new`].
#[repr(C)]
pub struct Planner<const N: usize> {
    /// Cost from the start of every reached cell ([`UNSEEN`] otherwise); final once popped.
    g: [u32; N],
    /// Direction index of the move that reached the cell, or [`ROOT`].
    parent: [u8; N],
    /// Next cell in the cell's bucket ([`Queue`]).
    next: [u16; N],
    /// Previous cell in the cell's bucket ([`Queue`]).
    prev: [u16; N],
    width: u16,
    searched: Searched,
    start: u16,
    expanded: u16,
}

/// Planner for the 50 mm grid (2400 cells, 21.6 KB).
pub type Planner50 = Planner<{ Resolution::Mm50.cells() }>;
/// Planner for the 100 mm grid (600 cells, 5.4 KB).
pub type Planner100 = Planner<{ Resolution::Mm100.cells() }>;

impl<const N: usize> Default for Planner<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Planner<N> {
    /// Empty working memory (const and all-zero, so it can live in a `static` in .bss).
    pub const fn new() -> Planner<N> {
        assert!(N < HEAD as usize, "Planner: too many cells for u16 indices");
        Planner {
            // All-zero so a `static` planner lands in .bss, not in flash-copied .data: `search`
            // initialises `g` and the heads, and the rest is read only where `search` wrote.
            g: [0; N],
            parent: [0; N],
            next: [0; N],
            prev: [0; N],
            width: 0, // set by `search`, read only after one
            searched: Searched::Nothing,
            start: 0,
            expanded: 0,
        }
    }

    /// A new planner made in place in `slot` (zeroed memory is [`Planner::new`]), for memory a
    /// firmware image places itself (a RAM bank the start-up code does not zero), without the
    /// 21.6 KB value passing through the stack.
    pub fn init_zeroed(slot: &mut core::mem::MaybeUninit<Planner<N>>) -> &mut Planner<N> {
        // SAFETY: every field is an integer, an array of integers or the `repr(u8)` `Searched`
        // whose discriminant 0 is `Nothing` (no payload): all-zero bytes are a valid planner,
        // equal to `Planner::new()` (tested).
        unsafe {
            slot.as_mut_ptr().write_bytes(0, 1);
            slot.assume_init_mut()
        }
    }

    /// Plans from the robot's position to `target`: validates both, runs A* and returns the
    /// next waypoint by the seed's simplification.
    pub fn plan(&mut self, map: &Map, from: Point, target: Point) -> Result<Plan, PlanError> {
        match map.blocker_at(target) {
            None => {}
            Some(Blocker::OffTable) => return Err(PlanError::TargetOffTable(target)),
            Some(Blocker::Obstacle(i)) => return Err(PlanError::TargetInObstacle(target, i)),
            Some(Blocker::Opponent(i)) => return Err(PlanError::TargetAtOpponent(target, i)),
        }
        let (start, pushed) = self.start_cell(map, from)?;
        let goal = goal_cell(map, target).ok_or(PlanError::NoPath { from, to: target })?;
        let cost = self
            .search(map, start, Some(goal))
            .ok_or(PlanError::NoPath { from, to: target })?;
        let steps = self.path_back().count().saturating_sub(1) as u16;
        let (next, fell_back) = self.next_waypoint(map, from, target);
        Ok(Plan {
            next,
            cost,
            steps,
            escape: pushed || fell_back,
            start,
            goal,
            expanded: self.expanded,
        })
    }

    /// Cost in tenths of mm of the grid path from `from` to `target`, for action scoring;
    /// `None` when unreachable or invalid. (The seed's `Astar_Compute_Cost`.)
    pub fn cost(&mut self, map: &Map, from: Point, target: Point) -> Option<u32> {
        self.plan(map, from, target).ok().map(|p| p.cost)
    }

    /// Costs from `from` to every cell at once (Dijkstra: A* without a goal); read them with
    /// [`cost_to`](Self::cost_to). One flood prices every action of the table.
    pub fn flood(&mut self, map: &Map, from: Point) -> Result<Cell, PlanError> {
        let (start, _) = self.start_cell(map, from)?;
        self.search(map, start, None);
        Ok(start)
    }

    /// After [`flood`](Self::flood): the grid cost from the flood's start to the cell of
    /// `target` (the same number [`plan`](Self::plan) gives), `None` when unreachable, the
    /// target invalid, or no flood was run.
    pub fn cost_to(&self, map: &Map, target: Point) -> Option<u32> {
        if self.searched != Searched::Flood || map.blocker_at(target).is_some() {
            return None;
        }
        let g = goal_cell(map, target)?;
        // After a flood every reached cell has been popped: its cost is final.
        let g = self.g[map.index(g)];
        (g != UNSEEN).then_some(g)
    }

    /// Cells the last search expanded.
    pub fn expanded(&self) -> u16 {
        self.expanded
    }

    /// The last path's cells from its goal back to its start (empty if the last search was
    /// not a successful path search).
    pub fn path_back(&self) -> PathBack<'_, N> {
        let next = match self.searched {
            Searched::Path { goal } => Some(goal),
            _ => None,
        };
        PathBack {
            planner: self,
            next,
        }
    }

    /// The whole simplified route of the last [`plan`](Self::plan), from `from` to
    /// `target`, as the robot would drive it if nothing changed: the seed's rule applied from
    /// each waypoint in turn (`M` waypoints at most; the route is cut there).
    pub fn route<const M: usize>(
        &self,
        map: &Map,
        from: Point,
        target: Point,
    ) -> heapless::Vec<Point, M> {
        let mut out = heapless::Vec::new();
        // Node k counts from the target: 0 = target, 1 = goal cell, ..., len-1 = start cell.
        let len = self.path_back().count() + 1;
        let mut here = from;
        let mut here_k = len; // the robot is beyond the start cell
        while here_k > 0 {
            let mut chosen = here_k - 1; // fall back to the next node
            for k in 0..here_k {
                let p = self.node(map, target, k);
                if map.segment_clear(here, p) {
                    chosen = k;
                    break;
                }
            }
            here = self.node(map, target, chosen);
            here_k = chosen;
            if out.push(here).is_err() {
                break;
            }
        }
        out
    }

    fn node(&self, map: &Map, target: Point, k: usize) -> Point {
        if k == 0 {
            target
        } else {
            // `path_back` is non-empty after a successful plan.
            self.path_back()
                .nth(k - 1)
                .map(|c| map.centre(c))
                .unwrap_or(target)
        }
    }

    /// The seed's simplification: from the last node, walk back toward the robot until the
    /// segment robot → node crosses no contour. Returns the node and whether no node was in
    /// sight (then the start cell's centre, or the first step when the robot already stands
    /// there).
    fn next_waypoint(&self, map: &Map, from: Point, target: Point) -> (Point, bool) {
        if map.segment_clear(from, target) {
            return (target, false);
        }
        let mut first_step = target;
        let mut start_centre = target;
        for cell in self.path_back() {
            let p = map.centre(cell);
            if map.segment_clear(from, p) {
                return (p, false);
            }
            first_step = start_centre;
            start_centre = p;
        }
        if from.dist2(start_centre) <= 4 {
            (first_step, true)
        } else {
            (start_centre, true)
        }
    }

    /// The robot's cell, or, when it is blocked (pushed into an inflated obstacle, or an
    /// opponent came close), the nearest free cell within reach.
    fn start_cell(&self, map: &Map, from: Point) -> Result<(Cell, bool), PlanError> {
        let cell = map.cell_of(from).ok_or(PlanError::StartOffTable(from))?;
        let inside = map.blocker_at(from).is_some();
        if !map.is_blocked(cell) {
            return Ok((cell, inside));
        }
        let res = map.resolution();
        // Search a square twice the robot's radius (plus a cell) around the robot.
        let reach = 2 * map.robot_radius() / res.cell_mm() + 1;
        let mut best: Option<(i64, Cell)> = None;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (x, y) = (i32::from(cell.x) + dx, i32::from(cell.y) + dy);
                if x < 0 || y < 0 || x >= i32::from(res.width()) || y >= i32::from(res.height()) {
                    continue;
                }
                let c = Cell {
                    x: x as u16,
                    y: y as u16,
                };
                if map.is_blocked(c) {
                    continue;
                }
                let d = from.dist2(map.centre(c));
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, c));
                }
            }
        }
        best.map(|(_, c)| (c, true))
            .ok_or(PlanError::StartBlocked(from))
    }

    /// A* from `start` (a free cell) to `goal` (Dijkstra over the whole grid when `goal` is
    /// `None`). Returns the goal's cost.
    fn search(&mut self, map: &Map, start: Cell, goal: Option<Cell>) -> Option<u32> {
        let res = map.resolution();
        let cells = res.cells();
        assert!(cells <= N, "Planner: {N} cells cannot hold this grid");
        self.width = res.width();
        self.g[..cells].fill(UNSEEN);
        self.expanded = 0;
        self.searched = Searched::Nothing;
        let goal_i = goal.map_or(usize::MAX, |g| map.index(g));
        let goal_xy = goal.map_or((0, 0), |g| (i32::from(g.x), i32::from(g.y)));
        let si = map.index(start);
        debug_assert!(!map.is_blocked(start), "the search starts from a free cell");
        self.start = si as u16;
        // One loop per grid and kind of search, its width, costs and bucket shift constants
        // (no heuristic at all in a flood).
        const W50: usize = Resolution::Mm50.width() as usize;
        const S50: u32 = Resolution::Mm50.straight_cost();
        const D50: u32 = Resolution::Mm50.diagonal_cost();
        const B50: u32 = bucket_shift(Resolution::Mm50);
        const W100: usize = Resolution::Mm100.width() as usize;
        const S100: u32 = Resolution::Mm100.straight_cost();
        const D100: u32 = Resolution::Mm100.diagonal_cost();
        const B100: u32 = bucket_shift(Resolution::Mm100);
        let found = match (res, goal.is_some()) {
            (Resolution::Mm50, true) => {
                self.run::<W50, S50, D50, B50, true>(map, si, goal_i, goal_xy)
            }
            (Resolution::Mm50, false) => {
                self.run::<W50, S50, D50, B50, false>(map, si, goal_i, goal_xy)
            }
            (Resolution::Mm100, true) => {
                self.run::<W100, S100, D100, B100, true>(map, si, goal_i, goal_xy)
            }
            (Resolution::Mm100, false) => {
                self.run::<W100, S100, D100, B100, false>(map, si, goal_i, goal_xy)
            }
        };
        match found {
            Some(goal) => {
                self.searched = Searched::Path { goal: goal as u16 };
                Some(self.g[goal])
            }
            None => {
                if goal.is_none() {
                    self.searched = Searched::Flood;
                }
                None
            }
        }
    }

    /// The search loop on a grid `W` cells wide with steps `S` and `D` and buckets of
    /// `1 << SHIFT`, from `si` until `goal_i` (at `(gx, gy)`) is popped (its index returned) or
    /// the open set is empty. Without `GOAL` (a flood) there is no heuristic.
    fn run<const W: usize, const S: u32, const D: u32, const SHIFT: u32, const GOAL: bool>(
        &mut self,
        map: &Map,
        si: usize,
        goal_i: usize,
        (gx, gy): (i32, i32),
    ) -> Option<usize> {
        // Octile distance with steps `S - 2^SHIFT` and that plus 13/16 of `D - S`: see the
        // module doc.
        let heur = Heuristic {
            gx,
            gy,
            hs: S - (1 << SHIFT),
            hd_hs: (D - S) * 13 / 16,
        };
        let Planner {
            g,
            parent,
            next,
            prev,
            expanded,
            ..
        } = self;
        let mut queue = Queue {
            next,
            prev,
            heads: [NIL; BUCKETS],
            occupied: 0,
        };
        let mut count = 0u16;
        g[si] = 0;
        parent[si] = ROOT;
        let key = if GOAL {
            heur.at((si % W) as i32, (si / W) as i32)
        } else {
            0
        };
        queue.push(si, key >> SHIFT);
        // The ring position at or below the lowest open key's bucket: the open keys span
        // fewer buckets than the ring, so the first occupied bucket from here is the lowest.
        let mut bucket = 0u32;
        let found = loop {
            if queue.occupied == 0 {
                break None;
            }
            bucket =
                (bucket + queue.occupied.rotate_right(bucket).trailing_zeros()) % BUCKETS as u32;
            let cur = queue.pop(bucket as usize);
            count += 1;
            if cur == goal_i {
                break Some(cur);
            }
            let moves = map.moves(cur);
            if moves == 0 {
                continue; // a free cell boxed in (or the start on a blocked edge)
            }
            // A cell with moves is off the grid's edge: its 3 × 3 block is on the grid, and
            // the block's costs are one window of `g` (one bounds check for the 8 moves).
            let base = cur - W - 1;
            let win = &mut g[base..base + 2 * W + 3];
            let up = &mut parent[base..base + 2 * W + 3];
            let gc = win[W + 1];
            let (cx, cy) = ((cur % W) as i32, (cur / W) as i32);
            macro_rules! relax {
                ($k:literal, $off:expr, $cost:expr) => {
                    if moves & (1 << $k) != 0 {
                        let ng = gc + $cost;
                        let old = win[$off];
                        if ng < old {
                            // Not final (a popped cell's cost cannot be lowered): open or unseen.
                            let ni = base + $off;
                            if old != UNSEEN {
                                queue.unlink(ni);
                            }
                            win[$off] = ng;
                            up[$off] = $k;
                            let f = if GOAL {
                                ng + heur.at(cx + DX[$k], cy + DY[$k])
                            } else {
                                ng
                            };
                            queue.push(ni, f >> SHIFT);
                        }
                    }
                };
            }
            // Window offset of `(dx, dy)`: `(dy + 1) W + dx + 1`; moves as `DX`, `DY`.
            relax!(0, W + 2, S);
            relax!(1, W, S);
            relax!(2, 2 * W + 1, S);
            relax!(3, 1, S);
            relax!(4, 2 * W + 2, D);
            relax!(5, 2 * W, D);
            relax!(6, 2, D);
            relax!(7, 0, D);
        };
        *expanded = count;
        found
    }
}

/// The search's heuristic: octile distance to the goal cell `(gx, gy)` with straight steps
/// `hs` and diagonal steps `hs + hd_hs` (all zero for a flood).
#[derive(Clone, Copy)]
struct Heuristic {
    gx: i32,
    gy: i32,
    hs: u32,
    hd_hs: u32,
}

impl Heuristic {
    #[inline(always)]
    fn at(self, x: i32, y: i32) -> u32 {
        let (ax, ay) = ((x - self.gx).unsigned_abs(), (y - self.gy).unsigned_abs());
        let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
        hi * self.hs + lo * self.hd_hs
    }
}

/// The open set: a ring of buckets, each a doubly linked list threaded through the cells.
struct Queue<'a, const N: usize> {
    /// Next cell in the cell's bucket, or [`NIL`].
    next: &'a mut [u16; N],
    /// Previous cell in the cell's bucket, or `HEAD | bucket` for the bucket's first.
    prev: &'a mut [u16; N],
    /// First cell of each bucket, or [`NIL`].
    heads: [u16; BUCKETS],
    /// Bit `b` set when bucket `b` holds a cell.
    occupied: u32,
}

impl<const N: usize> Queue<'_, N> {
    /// Puts cell `i` first in bucket `key` (wrapped onto the ring).
    #[inline(always)]
    fn push(&mut self, i: usize, key: u32) {
        let b = key as usize % BUCKETS;
        let first = self.heads[b];
        self.next[i] = first;
        self.prev[i] = HEAD | b as u16;
        if first == NIL {
            self.occupied |= 1 << b;
        } else {
            self.prev[usize::from(first)] = i as u16;
        }
        self.heads[b] = i as u16;
    }

    /// Takes the first cell of bucket `b` (which holds one).
    #[inline(always)]
    fn pop(&mut self, b: usize) -> usize {
        let i = usize::from(self.heads[b]);
        let after = self.next[i];
        self.heads[b] = after;
        if after == NIL {
            self.occupied &= !(1 << b);
        } else {
            self.prev[usize::from(after)] = HEAD | b as u16;
        }
        i
    }

    /// Takes cell `i` out of its bucket.
    #[inline(always)]
    fn unlink(&mut self, i: usize) {
        let (before, after) = (self.prev[i], self.next[i]);
        if before & HEAD != 0 {
            let b = usize::from(before & !HEAD);
            self.heads[b] = after;
            if after == NIL {
                self.occupied &= !(1 << b);
            }
        } else {
            self.next[usize::from(before)] = after;
        }
        if after != NIL {
            self.prev[usize::from(after)] = before;
        }
    }
}

/// The cell to aim the search at for `target` (which is free): its own cell, or, when that
/// cell's centre is blocked, the nearest neighbouring free cell whose centre sees the target.
fn goal_cell(map: &Map, target: Point) -> Option<Cell> {
    let cell = map.cell_of(target)?;
    if !map.is_blocked(cell) {
        return Some(cell);
    }
    let mut best: Option<(i64, Cell)> = None;
    for k in 0..8 {
        let (x, y) = (i32::from(cell.x) + DX[k], i32::from(cell.y) + DY[k]);
        if x < 0 || y < 0 {
            continue;
        }
        let c = Cell {
            x: x as u16,
            y: y as u16,
        };
        if map.is_blocked(c) || !map.segment_clear(map.centre(c), target) {
            continue;
        }
        let d = target.dist2(map.centre(c));
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Iterator over the last path's cells, goal first.
pub struct PathBack<'a, const N: usize> {
    planner: &'a Planner<N>,
    next: Option<u16>,
}

impl<const N: usize> Iterator for PathBack<'_, N> {
    type Item = Cell;

    fn next(&mut self) -> Option<Cell> {
        let i = usize::from(self.next?);
        let p = self.planner;
        let w = usize::from(p.width);
        let d = p.parent[i];
        self.next = if d == ROOT {
            None
        } else {
            let k = usize::from(d);
            Some((i as i32 - (DX[k] + DY[k] * w as i32)) as u16)
        };
        Some(Cell {
            x: (i % w) as u16,
            y: (i / w) as u16,
        })
    }
}
