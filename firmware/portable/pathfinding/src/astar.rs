//! Grid A* (8-connected, octile heuristic, binary heap with decrease-key) and the seed's
//! next-waypoint simplification.
//!
//! All working memory is inside [`Planner`], sized by `N` cells at compile time (`const fn
//! new`, so the firmware keeps it in a `static`): 9 bytes a cell, 21.6 KB for the 50 mm grid.
use crate::geom::Point;
use crate::map::{Blocker, Cell, Map, Resolution};
use crate::PlanError;

/// `pos` marker: never reached by the current search.
const UNSEEN: u16 = u16::MAX;
/// `pos` marker: expanded (its cost is final).
const CLOSED: u16 = u16::MAX - 1;
/// `parent` marker: the search's start.
const ROOT: u8 = u8::MAX;

/// Neighbour offsets: 4 straight moves then 4 diagonal ones.
const DX: [i32; 8] = [1, -1, 0, 0, 1, -1, 1, -1];
const DY: [i32; 8] = [0, 0, 1, -1, 1, 1, -1, -1];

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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Searched {
    Nothing,
    Path { goal: u16 },
    Flood,
}

/// A* working memory for up to `N` cells (use [`Planner50`] or [`Planner100`]).
pub struct Planner<const N: usize> {
    /// `g + h` of every reached cell (`g` alone after a flood).
    f: [u32; N],
    /// Heap position of an open cell, or [`UNSEEN`] / [`CLOSED`].
    pos: [u16; N],
    /// Direction index of the move that reached the cell, or [`ROOT`].
    parent: [u8; N],
    /// Open cells, a binary min-heap on `f`.
    heap: [u16; N],
    len: usize,
    width: u16,
    cells: usize,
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
        assert!(
            N < CLOSED as usize,
            "Planner: too many cells for u16 indices"
        );
        Planner {
            f: [0; N],
            // All-zero so a `static` planner lands in .bss, not in flash-copied .data: `search`
            // initialises `pos`, and `parent` is read only along a searched path.
            pos: [0; N],
            parent: [0; N],
            heap: [0; N],
            len: 0,
            width: 0, // set by `search`, read only after one
            cells: 0,
            searched: Searched::Nothing,
            start: 0,
            expanded: 0,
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
        let i = map.index(g);
        (self.pos[i] == CLOSED).then_some(self.f[i])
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

    /// A* from `start` to `goal` (Dijkstra over the whole grid when `goal` is `None`).
    /// Returns the goal's cost.
    fn search(&mut self, map: &Map, start: Cell, goal: Option<Cell>) -> Option<u32> {
        let res = map.resolution();
        let cells = res.cells();
        assert!(cells <= N, "Planner: {N} cells cannot hold this grid");
        self.width = res.width();
        self.cells = cells;
        let (w, h) = (i32::from(res.width()), i32::from(res.height()));
        let (s, d) = (res.straight_cost(), res.diagonal_cost());
        let cost = [s, s, s, s, d, d, d, d];
        let delta: [i32; 8] = core::array::from_fn(|k| DX[k] + DY[k] * w);
        let blocked = map.blocked_bits();
        self.pos[..cells].fill(UNSEEN);
        self.len = 0;
        self.expanded = 0;
        self.searched = Searched::Nothing;
        let goal_i = goal.map(|g| map.index(g));
        let (gx, gy) = goal.map_or((0, 0), |g| (i32::from(g.x), i32::from(g.y)));
        let has_goal = goal.is_some();
        // Octile distance: exact on an empty grid with these step costs, so consistent.
        let heur = |x: i32, y: i32| -> u32 {
            if !has_goal {
                return 0;
            }
            let (ax, ay) = ((x - gx).unsigned_abs(), (y - gy).unsigned_abs());
            let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
            (hi - lo) * s + lo * d
        };
        let si = map.index(start);
        self.start = si as u16;
        self.f[si] = heur(i32::from(start.x), i32::from(start.y));
        self.parent[si] = ROOT;
        self.push(si as u16);
        while let Some(cur) = self.pop() {
            let cur = usize::from(cur);
            self.pos[cur] = CLOSED;
            self.expanded = self.expanded.saturating_add(1);
            let (cx, cy) = ((cur % w as usize) as i32, (cur / w as usize) as i32);
            let g = self.f[cur] - heur(cx, cy);
            if Some(cur) == goal_i {
                self.searched = Searched::Path { goal: cur as u16 };
                return Some(g);
            }
            for k in 0..8 {
                let (nx, ny) = (cx + DX[k], cy + DY[k]);
                if nx < 0 || ny < 0 || nx >= w || ny >= h {
                    continue;
                }
                let ni = (cur as i32 + delta[k]) as usize;
                if blocked.get(ni) || self.pos[ni] == CLOSED {
                    continue;
                }
                // No corner cutting: a diagonal needs both straight neighbours free.
                if k >= 4
                    && (blocked.get((cur as i32 + DX[k]) as usize)
                        || blocked.get((cur as i32 + DY[k] * w) as usize))
                {
                    continue;
                }
                let nf = g + cost[k] + heur(nx, ny);
                let p = self.pos[ni];
                if p == UNSEEN {
                    self.f[ni] = nf;
                    self.parent[ni] = k as u8;
                    self.push(ni as u16);
                } else if nf < self.f[ni] {
                    self.f[ni] = nf;
                    self.parent[ni] = k as u8;
                    self.sift_up(usize::from(p));
                }
            }
        }
        if goal.is_none() {
            self.searched = Searched::Flood;
        }
        None
    }

    fn push(&mut self, i: u16) {
        let at = self.len;
        self.heap[at] = i;
        self.pos[usize::from(i)] = at as u16;
        self.len += 1;
        self.sift_up(at);
    }

    fn pop(&mut self) -> Option<u16> {
        if self.len == 0 {
            return None;
        }
        let top = self.heap[0];
        self.len -= 1;
        if self.len > 0 {
            let last = self.heap[self.len];
            self.heap[0] = last;
            self.pos[usize::from(last)] = 0;
            self.sift_down(0);
        }
        Some(top)
    }

    fn sift_up(&mut self, mut at: usize) {
        let item = self.heap[at];
        let key = self.f[usize::from(item)];
        while at > 0 {
            let up = (at - 1) / 2;
            let other = self.heap[up];
            if self.f[usize::from(other)] <= key {
                break;
            }
            self.heap[at] = other;
            self.pos[usize::from(other)] = at as u16;
            at = up;
        }
        self.heap[at] = item;
        self.pos[usize::from(item)] = at as u16;
    }

    fn sift_down(&mut self, mut at: usize) {
        let item = self.heap[at];
        let key = self.f[usize::from(item)];
        loop {
            let l = 2 * at + 1;
            if l >= self.len {
                break;
            }
            let r = l + 1;
            let c = if r < self.len
                && self.f[usize::from(self.heap[r])] < self.f[usize::from(self.heap[l])]
            {
                r
            } else {
                l
            };
            let child = self.heap[c];
            if self.f[usize::from(child)] >= key {
                break;
            }
            self.heap[at] = child;
            self.pos[usize::from(child)] = at as u16;
            at = c;
        }
        self.heap[at] = item;
        self.pos[usize::from(item)] = at as u16;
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
