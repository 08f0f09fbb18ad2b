//! Property tests on random maps: a path never crosses an obstacle, its cost equals a
//! reference Dijkstra's, the simplification never lengthens it.
use pathfinding::{Cell, Circle, Map, Planner100, Planner50, Point, Rect, Resolution};
use proptest::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The reference: Dijkstra over the map's blocked cells, same step costs and corner rule,
/// written independently of the planner (std heap, lazy deletion).
fn dijkstra(map: &Map, start: Cell, goal: Cell) -> Option<u32> {
    let res = map.resolution();
    let (w, h) = (i32::from(res.width()), i32::from(res.height()));
    let mut dist = vec![u32::MAX; res.cells()];
    let idx = |x: i32, y: i32| (x + y * w) as usize;
    let free = |x: i32, y: i32| {
        x >= 0
            && y >= 0
            && x < w
            && y < h
            && !map.is_blocked(Cell {
                x: x as u16,
                y: y as u16,
            })
    };
    let mut heap = BinaryHeap::new();
    let (sx, sy) = (i32::from(start.x), i32::from(start.y));
    dist[idx(sx, sy)] = 0;
    heap.push(Reverse((0u32, sx, sy)));
    while let Some(Reverse((d, x, y))) = heap.pop() {
        if d > dist[idx(x, y)] {
            continue;
        }
        if (x, y) == (i32::from(goal.x), i32::from(goal.y)) {
            return Some(d);
        }
        for dx in -1..=1 {
            for dy in -1..=1 {
                if (dx, dy) == (0, 0) || !free(x + dx, y + dy) {
                    continue;
                }
                let diagonal = dx != 0 && dy != 0;
                if diagonal && (!free(x + dx, y) || !free(x, y + dy)) {
                    continue;
                }
                let step = if diagonal {
                    res.diagonal_cost()
                } else {
                    res.straight_cost()
                };
                let nd = d + step;
                if nd < dist[idx(x + dx, y + dy)] {
                    dist[idx(x + dx, y + dy)] = nd;
                    heap.push(Reverse((nd, x + dx, y + dy)));
                }
            }
        }
    }
    None
}

/// Independent oracle: does the segment enter the open interior of the rectangle?
/// (Liang–Barsky clipping in floating point.)
fn enters(r: &Rect, a: Point, b: Point) -> bool {
    let (x0, y0, x1, y1) = (
        f64::from(r.x0),
        f64::from(r.y0),
        f64::from(r.x1),
        f64::from(r.y1),
    );
    let (ax, ay) = (f64::from(a.x), f64::from(a.y));
    let (dx, dy) = (f64::from(b.x) - ax, f64::from(b.y) - ay);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
        if p == 0.0 {
            if q <= 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    t1 - t0 > 1e-9
}

fn dist_point_segment(p: Point, a: Point, b: Point) -> f64 {
    let (px, py) = (f64::from(p.x), f64::from(p.y));
    let (ax, ay) = (f64::from(a.x), f64::from(a.y));
    let (dx, dy) = (f64::from(b.x) - ax, f64::from(b.y) - ay);
    let len2 = dx * dx + dy * dy;
    let t = if len2 == 0.0 {
        0.0
    } else {
        (((px - ax) * dx + (py - ay) * dy) / len2).clamp(0.0, 1.0)
    };
    ((ax + t * dx - px).powi(2) + (ay + t * dy - py).powi(2)).sqrt()
}

fn len(a: Point, b: Point) -> f64 {
    (a.dist2(b) as f64).sqrt()
}

#[derive(Debug, Clone)]
struct Case {
    fine: bool,
    radius: i32,
    rects: Vec<Rect>,
    opponents: Vec<Circle>,
    from: Point,
    to: Point,
}

fn case() -> impl Strategy<Value = Case> {
    let rect = (0..3000i32, 0..2000i32, 10..900i32, 10..700i32)
        .prop_map(|(x, y, w, h)| Rect::new(x, y, x + w, y + h));
    let opp =
        (0..3000i32, 0..2000i32, 50..200i32).prop_map(|(x, y, r)| Circle::new(Point::new(x, y), r));
    (
        prop::bool::weighted(0.3),
        40..200i32,
        prop::collection::vec(rect, 0..8),
        prop::collection::vec(opp, 0..3),
        (0..=3000i32, 0..=2000i32),
        (0..=3000i32, 0..=2000i32),
    )
        .prop_map(|(fine, radius, rects, opponents, f, t)| Case {
            fine,
            radius,
            rects,
            opponents,
            from: Point::new(f.0, f.1),
            to: Point::new(t.0, t.1),
        })
}

fn build(c: &Case) -> Map {
    let res = if c.fine {
        Resolution::Mm50
    } else {
        Resolution::Mm100
    };
    let mut map = Map::new(res, c.radius).unwrap();
    for r in &c.rects {
        map.add_obstacle(*r).unwrap();
    }
    map.set_opponents(&c.opponents).unwrap();
    map
}

fn check(c: &Case) -> Result<(), TestCaseError> {
    let map = build(c);
    let mut p50: Box<Planner50> = Box::new(Planner50::new());
    let mut p100: Box<Planner100> = Box::new(Planner100::new());
    // Both planners share the code; use the one sized for the grid.
    macro_rules! run {
        ($p:expr) => {{
            let p = $p;
            let plan = p.plan(&map, c.from, c.to);
            let route = p.route::<256>(&map, c.from, c.to);
            let path: Vec<Cell> = p.path_back().collect();
            (plan, route, path)
        }};
    }
    let (plan, route, path) = if c.fine {
        run!(&mut *p50)
    } else {
        run!(&mut *p100)
    };
    let start_ok =
        map.blocker_at(c.from).is_none() && map.cell_of(c.from).is_some_and(|s| !map.is_blocked(s));
    let plan = match plan {
        Ok(plan) => plan,
        Err(e) => {
            // Errors must be the right ones.
            if map.blocker_at(c.to).is_none() && start_ok {
                let s = map.cell_of(c.from).unwrap();
                let g = map.cell_of(c.to).unwrap();
                if !map.is_blocked(g) {
                    prop_assert_eq!(
                        dijkstra(&map, s, g),
                        None,
                        "planner said {} but the reference finds a path",
                        e
                    );
                }
            }
            return Ok(());
        }
    };
    prop_assert!(
        map.blocker_at(c.to).is_none(),
        "planned to a blocked target"
    );
    // The grid path: free cells, adjacent steps, no corner cutting, from start to goal.
    prop_assert_eq!(path.first().copied(), Some(plan.goal));
    prop_assert_eq!(path.last().copied(), Some(plan.start));
    prop_assert_eq!(path.len(), usize::from(plan.steps) + 1);
    let mut cost = 0;
    for w in path.windows(2) {
        let (a, b) = (w[1], w[0]);
        prop_assert!(!map.is_blocked(a) && !map.is_blocked(b));
        let (dx, dy) = (
            i32::from(b.x) - i32::from(a.x),
            i32::from(b.y) - i32::from(a.y),
        );
        prop_assert!(dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0));
        if dx != 0 && dy != 0 {
            let (c1, c2) = (Cell { x: b.x, y: a.y }, Cell { x: a.x, y: b.y });
            prop_assert!(!map.is_blocked(c1), "corner cut");
            prop_assert!(!map.is_blocked(c2), "corner cut");
            cost += map.resolution().diagonal_cost();
        } else {
            cost += map.resolution().straight_cost();
        }
    }
    prop_assert_eq!(cost, plan.cost);
    // Optimal: equals the reference Dijkstra.
    prop_assert_eq!(dijkstra(&map, plan.start, plan.goal), Some(plan.cost));
    // The simplified route ends at the target, starting with the plan's next waypoint.
    prop_assert_eq!(route.first().copied(), Some(plan.next));
    prop_assert_eq!(route.last().copied(), Some(c.to));
    // Never lengthens: the route is no longer than the grid path it shortcuts
    // (robot → start cell → ... → goal cell → target).
    let mut raw = vec![c.from];
    raw.extend(path.iter().rev().map(|&cell| map.centre(cell)));
    raw.push(c.to);
    let raw_len: f64 = raw.windows(2).map(|w| len(w[0], w[1])).sum();
    let mut poly = vec![c.from];
    poly.extend(route.iter().copied());
    let route_len: f64 = poly.windows(2).map(|w| len(w[0], w[1])).sum();
    prop_assert!(
        route_len <= raw_len + 1e-6,
        "route {} > grid path {}",
        route_len,
        raw_len
    );
    prop_assert!(route.len() <= path.len() + 1);
    // Never crosses an obstacle: no segment enters an inflated rectangle or comes within
    // reach of an opponent (the escape segment, leaving a blocked start, excepted).
    if !plan.escape {
        for w in poly.windows(2) {
            for r in map.obstacles() {
                prop_assert!(
                    !enters(r, w[0], w[1]),
                    "{:?}->{:?} enters {:?}",
                    w[0],
                    w[1],
                    r
                );
            }
            for o in map.opponents() {
                prop_assert!(
                    dist_point_segment(o.centre, w[0], w[1]) > f64::from(o.radius) - 1e-9,
                    "{:?}->{:?} hits opponent {:?}",
                    w[0],
                    w[1],
                    o
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn paths_are_optimal_clear_and_never_lengthened(c in case()) {
        check(&c)?;
    }

    #[test]
    fn flood_costs_equal_plan_costs(c in case()) {
        let map = build(&c);
        let mut a: Box<Planner50> = Box::new(Planner50::new());
        let mut b: Box<Planner50> = Box::new(Planner50::new());
        if a.flood(&map, c.from).is_ok() {
            let via_flood = a.cost_to(&map, c.to);
            let via_plan = b.plan(&map, c.from, c.to).ok().map(|p| p.cost);
            prop_assert_eq!(via_flood, via_plan);
        }
    }
}

/// The oracle itself must be able to fail.
#[test]
fn oracle_sees_a_crossing() {
    let r = Rect::new(100, 100, 200, 200);
    assert!(enters(&r, Point::new(0, 150), Point::new(300, 150)));
    assert!(!enters(&r, Point::new(0, 100), Point::new(300, 100)));
    assert!(!enters(&r, Point::new(0, 250), Point::new(300, 250)));
}
