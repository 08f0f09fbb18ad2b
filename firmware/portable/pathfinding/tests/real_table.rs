//! Paths on the real 2015 table (insta snapshots), bad input, and the re-planning policy.
use pathfinding::{
    table2015, Cell, Circle, Map, MapError, NavConfig, NavEvent, NavOrder, NavStatus, Navigator,
    PlanError, Planner50, Point, Rect, Resolution,
};
use std::fmt::Write as _;

const RADIUS: i32 = 150;
const START: Point = Point::new(200, 1000);

fn planner() -> Box<Planner50> {
    Box::new(Planner50::new())
}

/// The grid as text, Y up: `#` blocked, `.` free, `o` path cell, `O` opponent-blocked,
/// digits: the route's waypoints (1 = next), `S` the robot.
fn ascii(map: &Map, p: &Planner50, from: Point, route: &[Point]) -> String {
    let path: Vec<Cell> = p.path_back().collect();
    let res = map.resolution();
    let mut out = String::new();
    for y in (0..res.height()).rev() {
        for x in 0..res.width() {
            let c = Cell { x, y };
            let ch = if map.cell_of(from) == Some(c) {
                'S'
            } else if let Some(i) = route.iter().position(|&w| map.cell_of(w) == Some(c)) {
                char::from_digit((i as u32 + 1) % 36, 36).unwrap()
            } else if path.contains(&c) {
                'o'
            } else if map.is_statically_blocked(c) {
                '#'
            } else if map.is_blocked(c) {
                'O'
            } else {
                '.'
            };
            out.push(ch);
        }
        out.push('\n');
    }
    out
}

/// Every target the 2015 strategy drives to (yellow side), from the start zone.
#[test]
fn routes_from_the_start_zone() {
    let map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    let mut p = planner();
    let targets = [
        ("clapperboard 320", Point::new(320, 180)),
        ("clapperboard 920", Point::new(920, 180)),
        ("clapperboard 2380", Point::new(2380, 180)),
        ("cup 910,1170", Point::new(910, 1170)),
        ("cup 250,250", Point::new(250, 250)),
        ("cup 1500,350", Point::new(1500, 350)),
        ("stand 90,1800", Point::new(200, 1800)),
        ("stand 850,1900", Point::new(780, 1780)),
        ("stand 870,645", Point::new(870, 645)),
        ("stand 1300,600", Point::new(1300, 600)),
        ("stand 1100,230", Point::new(1100, 330)),
        ("stand 90,150", Point::new(200, 180)),
        ("stairs foot", Point::new(1250, 1230)),
        ("green start zone", Point::new(2800, 1000)),
    ];
    let mut out = String::new();
    for (name, to) in targets {
        let plan = p
            .plan(&map, START, to)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let route = p.route::<32>(&map, START, to);
        writeln!(
            out,
            "{name:<18} to ({:>4},{:>4}): {:>3} grid steps -> {} moves, cost {:>4} mm, next ({},{}), route {:?}",
            to.x,
            to.y,
            plan.steps,
            route.len(),
            plan.cost_mm(),
            plan.next.x,
            plan.next.y,
            route.iter().map(|w| (w.x, w.y)).collect::<Vec<_>>()
        )
        .unwrap();
        assert!(route.len() <= usize::from(plan.steps) + 1);
        assert_eq!(route.last(), Some(&to));
    }
    insta::assert_snapshot!("routes_from_start_zone", out);
}

/// Around the stairs to the green side, and the same route with an opponent in the way.
#[test]
fn around_the_stairs_with_and_without_an_opponent() {
    let mut map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    let (from, to) = (Point::new(700, 1750), Point::new(2300, 1750));
    let mut p = planner();
    let plan = p.plan(&map, from, to).unwrap();
    let route = p.route::<32>(&map, from, to);
    let clear = ascii(&map, &p, from, &route);
    assert!(route.len() >= 3, "the stairs force a detour: {route:?}");
    assert!(
        usize::from(plan.steps) > 2 * route.len(),
        "simplification: {} steps, {route:?}",
        plan.steps
    );
    insta::assert_snapshot!(
        "stairs_clear",
        format!(
            "steps {} moves {} cost {} mm\n{clear}",
            plan.steps,
            route.len(),
            plan.cost_mm()
        )
    );
    map.set_opponents(&[Circle::new(Point::new(1500, 1250), 150)])
        .unwrap();
    let plan2 = p.plan(&map, from, to).unwrap();
    let route2 = p.route::<32>(&map, from, to);
    assert!(plan2.cost > plan.cost, "the opponent lengthens the path");
    insta::assert_snapshot!(
        "stairs_opponent",
        format!(
            "steps {} moves {} cost {} mm\n{}",
            plan2.steps,
            route2.len(),
            plan2.cost_mm(),
            ascii(&map, &p, from, &route2)
        )
    );
}

#[test]
fn bad_targets_and_starts() {
    let mut map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    let mut p = planner();
    // Off the table.
    let off = Point::new(3100, 500);
    assert_eq!(
        p.plan(&map, START, off),
        Err(PlanError::TargetOffTable(off))
    );
    assert_eq!(
        p.plan(&map, START, Point::new(-1, 500)),
        Err(PlanError::TargetOffTable(Point::new(-1, 500)))
    );
    // Inside the stairs (obstacle 4: after the 4 borders).
    let stairs = Point::new(1500, 1700);
    assert_eq!(
        p.plan(&map, START, stairs),
        Err(PlanError::TargetInObstacle(stairs, 4))
    );
    // Too close to a border for the robot's centre.
    let edge = Point::new(1000, 100);
    assert!(matches!(
        p.plan(&map, START, edge),
        Err(PlanError::TargetInObstacle(_, 2))
    ));
    // Start off the table.
    assert_eq!(
        p.plan(&map, Point::new(0, -5), Point::new(1000, 1000)),
        Err(PlanError::StartOffTable(Point::new(0, -5)))
    );
    // Pushed into the inflated stairs: escape to the nearest free cell, straight.
    let pushed = Point::new(1500, 1330);
    let plan = p.plan(&map, pushed, Point::new(1500, 600)).unwrap();
    assert!(plan.escape);
    assert!(!map.is_blocked(plan.start));
    assert!(map.blocker_at(plan.next).is_none());
    assert!(pushed.dist(plan.next) <= 2 * RADIUS as u32);
    // Deep in the stairs: nothing free within reach.
    let deep = Point::new(1500, 1750);
    assert_eq!(
        p.plan(&map, deep, Point::new(1500, 600)),
        Err(PlanError::StartBlocked(deep))
    );
    // Target within reach of an opponent.
    map.set_opponents(&[Circle::new(Point::new(1500, 600), 150)])
        .unwrap();
    let near = Point::new(1600, 600);
    assert_eq!(
        p.plan(&map, START, near),
        Err(PlanError::TargetAtOpponent(near, 0))
    );
    // An opponent closing the start zone's mouth: no path out.
    map.set_opponents(&[Circle::new(Point::new(560, 1000), 150)])
        .unwrap();
    let e = p.plan(&map, START, Point::new(1500, 600)).unwrap_err();
    assert_eq!(
        e,
        PlanError::NoPath {
            from: START,
            to: Point::new(1500, 600)
        }
    );
    assert_eq!(e.to_string(), "no path from (200, 1000) to (1500, 600) mm");
    // Errors are core::error::Error.
    let _: &dyn core::error::Error = &e;
}

#[test]
fn bad_maps() {
    assert_eq!(
        Map::new(Resolution::Mm50, 0).err(),
        Some(MapError::BadRadius(0))
    );
    assert_eq!(
        Map::new(Resolution::Mm50, 501).err(),
        Some(MapError::BadRadius(501))
    );
    let mut map = Map::new(Resolution::Mm100, 100).unwrap();
    let mut n = map.obstacles().len();
    while n < pathfinding::MAX_OBSTACLES {
        map.add_obstacle(Rect::new(0, 0, 10, 10)).unwrap();
        n += 1;
    }
    assert_eq!(
        map.add_obstacle(Rect::new(0, 0, 10, 10)),
        Err(MapError::TooManyObstacles)
    );
    let o = Circle::new(Point::new(1000, 1000), 100);
    assert_eq!(map.set_opponents(&[o; 5]), Err(MapError::TooManyOpponents));
    assert!(MapError::TooManyObstacles.to_string().contains("24"));
}

/// The 100 mm grid plans the same table.
#[test]
fn coarse_grid() {
    let map = table2015::map(Resolution::Mm100, RADIUS).unwrap();
    let mut p: Box<pathfinding::Planner100> = Box::new(pathfinding::Planner100::new());
    let plan = p.plan(&map, START, Point::new(2300, 1750)).unwrap();
    let route = p.route::<32>(&map, START, Point::new(2300, 1750));
    insta::assert_snapshot!(
        "coarse_route",
        format!(
            "steps {} moves {} cost {} mm route {:?}",
            plan.steps,
            route.len(),
            plan.cost_mm(),
            route.iter().map(|w| (w.x, w.y)).collect::<Vec<_>>()
        )
    );
}

fn drive(pose: &mut Point, target: Point, mm: i32) {
    let d = pose.dist(target) as i32;
    if d <= mm {
        *pose = target;
    } else {
        pose.x += (target.x - pose.x) * mm / d;
        pose.y += (target.y - pose.y) * mm / d;
    }
}

/// An opponent steps onto the current segment: stop, then go around it.
#[test]
fn navigator_stops_when_blocked_and_replans_around() {
    let mut map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    let mut p = planner();
    let mut nav = Navigator::new(NavConfig::default());
    let goal = Point::new(1400, 600);
    let mut pose = Point::new(600, 600);
    nav.go(goal);
    let t = nav.tick(&map, &mut p, pose);
    assert_eq!(t.order, Some(NavOrder::Goto(goal)), "direct line at first");
    drive(&mut pose, goal, 50);
    // The opponent appears on the segment.
    map.set_opponents(&[Circle::new(Point::new(1000, 600), 150)])
        .unwrap();
    let t = nav.tick(&map, &mut p, pose);
    assert_eq!(t.order, Some(NavOrder::Stop));
    assert_eq!(t.event, Some(NavEvent::SegmentBlocked));
    // Next tick: a detour waypoint, clear of the opponent.
    let t = nav.tick(&map, &mut p, pose);
    let Some(NavOrder::Goto(wp)) = t.order else {
        panic!("{t:?}")
    };
    assert_ne!(wp, goal);
    assert!(map.segment_clear(pose, wp));
    // Drive it out; the robot gets to the goal.
    let mut arrived = false;
    let mut target = wp;
    for _ in 0..200 {
        drive(&mut pose, target, 50);
        let t = nav.tick(&map, &mut p, pose);
        if let Some(NavOrder::Goto(w)) = t.order {
            target = w;
        }
        if t.status == NavStatus::Arrived {
            arrived = true;
            break;
        }
    }
    assert!(arrived, "{:?}", nav.status());
    assert!(pose.dist(goal) <= 15, "{pose:?}");
}

/// The obstacle vanishes: the current segment is kept until its waypoint (no oscillation).
#[test]
fn navigator_keeps_its_segment_when_the_obstacle_vanishes() {
    let mut map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    map.set_opponents(&[Circle::new(Point::new(1000, 600), 150)])
        .unwrap();
    let mut p = planner();
    let mut nav = Navigator::new(NavConfig::default());
    let goal = Point::new(1400, 600);
    let mut pose = Point::new(600, 600);
    nav.go(goal);
    let Some(NavOrder::Goto(wp)) = nav.tick(&map, &mut p, pose).order else {
        panic!()
    };
    assert_ne!(wp, goal);
    drive(&mut pose, wp, 50);
    map.set_opponents(&[]).unwrap();
    let t = nav.tick(&map, &mut p, pose);
    assert_eq!(t.order, None, "no new order while the segment is clear");
    assert_eq!(t.event, Some(NavEvent::KeptSegment));
    assert_eq!(t.status, NavStatus::Driving(wp));
    // At the waypoint, the new plan: straight to the goal now.
    pose = wp;
    let t = nav.tick(&map, &mut p, pose);
    assert_eq!(t.order, Some(NavOrder::Goto(goal)));
    assert_eq!(t.event, Some(NavEvent::WaypointReached));
}

/// No path: the move fails after `patience` ticks; an invalid target fails at once.
#[test]
fn navigator_reports_no_path_to_the_caller() {
    let mut map = table2015::map(Resolution::Mm50, RADIUS).unwrap();
    map.set_opponents(&[Circle::new(Point::new(560, 1000), 150)])
        .unwrap();
    let mut p = planner();
    let mut nav = Navigator::new(NavConfig {
        arrive_mm: 15,
        patience: 3,
    });
    nav.go(Point::new(1500, 600));
    assert_eq!(nav.tick(&map, &mut p, START).status, NavStatus::Stopped);
    assert_eq!(nav.tick(&map, &mut p, START).status, NavStatus::Stopped);
    let t = nav.tick(&map, &mut p, START);
    assert!(
        matches!(t.status, NavStatus::Failed(PlanError::NoPath { .. })),
        "{t:?}"
    );
    assert_eq!(nav.tick(&map, &mut p, START).status, NavStatus::Idle);
    nav.go(Point::new(1500, 1700));
    assert!(matches!(
        nav.tick(&map, &mut p, START).status,
        NavStatus::Failed(PlanError::TargetInObstacle(..))
    ));
}
