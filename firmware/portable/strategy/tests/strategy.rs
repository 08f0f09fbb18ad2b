//! The action table, the selection rule and the executor on the 2015 table.
use pathfinding::{table2015, Circle, Map, Planner50, Point, Resolution};
use proptest::prelude::*;
use strategy::{
    check_table, game2015, ActionDef, ActionState, Colour, Config, Event, Interruption, Order,
    Robot, Robots, Step, Strategy, TableError, Weights, MATCH_MS,
};

fn map() -> Map {
    table2015::map(Resolution::Mm50, 150).unwrap()
}

fn planner() -> Box<Planner50> {
    Box::new(Planner50::new())
}

fn big(colour: Colour) -> Config {
    Config::new(Robot::Big, colour)
}

/// A robot that drives 50 mm per 100 ms tick toward its last `Goto`, and stops on `Stop`.
struct Kinematic {
    pose: Point,
    target: Option<Point>,
}

impl Kinematic {
    fn apply(&mut self, orders: &[Order]) {
        for o in orders {
            match o {
                Order::Goto(p) => self.target = Some(*p),
                Order::Stop => self.target = None,
                Order::Servos(_) => {}
            }
        }
    }
    fn step(&mut self) {
        if let Some(t) = self.target {
            let d = self.pose.dist(t) as i32;
            if d <= 50 {
                self.pose = t;
                self.target = None;
            } else {
                self.pose.x += (t.x - self.pose.x) * 50 / d;
                self.pose.y += (t.y - self.pose.y) * 50 / d;
            }
        }
    }
}

fn name(s: &Strategy, i: u8) -> &'static str {
    s.actions()[usize::from(i)].def.name
}

/// Plays a match with no opponent; returns the log and the score.
fn play(colour: Colour) -> (String, u16) {
    let map = map();
    let mut p = planner();
    let mut s = Strategy::new(&game2015::ACTIONS, big(colour)).unwrap();
    assert_eq!(s.check_start_points(&map), 0);
    let mut robot = Kinematic {
        pose: colour.apply(game2015::START),
        target: None,
    };
    let mut log = String::new();
    for t in (0..=MATCH_MS).step_by(100) {
        let out = s.tick(t, robot.pose, &map, &mut p);
        robot.apply(&out.orders);
        for e in &out.events {
            let line = match *e {
                Event::Selected {
                    action,
                    value,
                    cost_mm,
                    step,
                } => {
                    format!(
                        "select {} value {value} cost {cost_mm} mm step {step}",
                        name(&s, action)
                    )
                }
                Event::Done { action, points } => format!("done {} +{points}", name(&s, action)),
                Event::Interrupted {
                    action, step, why, ..
                } => {
                    format!("interrupted {} at step {step}: {why:?}", name(&s, action))
                }
                Event::StepDone { .. } => continue,
                other => format!("{other:?}"),
            };
            log.push_str(&format!("{:>5.1}s {line}\n", f64::from(t) / 1000.0));
        }
        robot.step();
    }
    (log, s.score())
}

#[test]
fn the_2015_table_is_well_formed_and_reachable() {
    assert_eq!(check_table(&game2015::ACTIONS), Ok(()));
    let mut p = planner();
    for colour in [Colour::Yellow, Colour::Green] {
        let m = map();
        let from = colour.apply(game2015::START);
        for a in &game2015::ACTIONS {
            for step in a.steps {
                if let Step::Go(pt) = step {
                    let pt = colour.apply(*pt);
                    p.plan(&m, from, pt)
                        .unwrap_or_else(|e| panic!("{} {colour:?}: {e}", a.name));
                }
            }
        }
    }
}

#[test]
fn a_match_without_opponent() {
    let (log, score) = play(Colour::Yellow);
    insta::assert_snapshot!("match_yellow_no_opponent", format!("score {score}\n{log}"));
    // Every action the big robot may do is done.
    let total: u16 = game2015::ACTIONS
        .iter()
        .filter(|a| a.robots != Robots::Small)
        .map(|a| a.points)
        .sum();
    assert_eq!(score, total, "{log}");
    assert!(log.contains("MatchEnd"));
}

#[test]
fn green_mirrors_yellow() {
    let (yellow, ys) = play(Colour::Yellow);
    let (green, gs) = play(Colour::Green);
    assert_eq!(ys, gs);
    // The same actions done (the order may differ: cells are not mirror-exact for points on
    // cell borders, so near-equal values can swap).
    let picks = |log: &str| {
        log.lines()
            .filter_map(|l| l.split("select ").nth(1))
            .map(|l| l.split(' ').next().unwrap().to_string())
            .collect::<std::collections::BTreeSet<_>>()
    };
    assert_eq!(picks(&yellow), picks(&green));
    assert!(green.contains("done clapperboard_2380"), "{green}");
}

#[test]
fn selection_follows_the_seed_rule() {
    let m = map();
    let mut p = planner();
    let mut s = Strategy::new(&game2015::ACTIONS, big(Colour::Yellow)).unwrap();
    let (best, value, cost) = s.select(0, game2015::START, &m, &mut p).unwrap();
    // Recompute every value by hand from per-action A* costs.
    let w = Weights::default();
    let mut expect: Option<(usize, i32)> = None;
    for (i, a) in game2015::ACTIONS.iter().enumerate() {
        if a.robots == Robots::Small || a.earliest_ms > 0 {
            assert_eq!(s.actions()[i].cost_mm, None, "{} is not priced", a.name);
            continue;
        }
        let c = p.plan(&m, game2015::START, a.start).unwrap().cost_mm();
        assert_eq!(s.actions()[i].cost_mm, Some(c), "{}", a.name);
        let v = c as i32 * w.k_distance
            + i32::from(a.points) * w.k_points
            + i32::from(a.priority) * w.k_priority;
        if expect.is_none_or(|(_, ev)| v > ev) {
            expect = Some((i, v));
        }
    }
    assert_eq!(Some((usize::from(best), value)), expect);
    assert_eq!(Some(cost), s.actions()[usize::from(best)].cost_mm);
    // Taken by the other robot: skipped.
    s.remote_update(best, ActionState::InProgress, 0);
    assert_eq!(
        s.actions()[usize::from(best)].state,
        ActionState::InProgressByOther
    );
    let (second, _, _) = s.select(0, game2015::START, &m, &mut p).unwrap();
    assert_ne!(second, best);
}

static WINDOWED: [ActionDef; 3] = [
    ActionDef {
        name: "late",
        points: 50,
        priority: 0,
        start: Point::new(1500, 600),
        earliest_ms: 10_000,
        latest_ms: 20_000,
        robots: Robots::Both,
        steps: &[Step::Wait(100)],
    },
    ActionDef {
        name: "near",
        points: 1,
        priority: 0,
        start: Point::new(600, 1000),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[Step::Wait(100)],
    },
    ActionDef {
        name: "small_only",
        points: 90,
        priority: 9,
        start: Point::new(600, 1000),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Small,
        steps: &[Step::Wait(100)],
    },
];

#[test]
fn time_windows_and_robots() {
    let m = map();
    let mut p = planner();
    let mut s = Strategy::new(&WINDOWED, big(Colour::Yellow)).unwrap();
    assert_eq!(s.actions()[2].state, ActionState::Impossible);
    let pick =
        |s: &mut Strategy, p: &mut Planner50, t| s.select(t, game2015::START, &m, p).map(|b| b.0);
    assert_eq!(pick(&mut s, &mut p, 0), Some(1), "late is not open yet");
    assert_eq!(
        pick(&mut s, &mut p, 10_000),
        Some(0),
        "late is open and worth more"
    );
    assert_eq!(pick(&mut s, &mut p, 20_000), Some(1), "late is closed");
}

/// An opponent sits where the action drives: it goes back to waiting for 5 s and resumes at
/// its step once the opponent has gone.
#[test]
fn a_failed_move_waits_5_s_and_resumes_at_its_step() {
    static TWO_LEGS: [ActionDef; 1] = [ActionDef {
        name: "two_legs",
        points: 3,
        priority: 0,
        start: Point::new(600, 1000),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(Point::new(600, 1000)),
            Step::Servos {
                time_ms: 200,
                servos: &[(16, 300, 600)],
            },
            Step::Go(Point::new(200, 1000)),
        ],
    }];
    let mut m = map();
    let mut p = planner();
    let mut s = Strategy::new(&TWO_LEGS, big(Colour::Yellow)).unwrap();
    let mut robot = Kinematic {
        pose: Point::new(1200, 1000),
        target: None,
    };
    let mut events = Vec::new();
    let mut servo_orders = 0;
    for t in (0..20_000).step_by(100) {
        // The opponent sits in the start zone, on the way home, from 1.3 s to 8 s.
        let opp = (1_300..8_000).contains(&t);
        let mouth = [Circle::new(Point::new(250, 1000), 150)];
        m.set_opponents(if opp { &mouth[..] } else { &[] }).unwrap();
        let out = s.tick(t, robot.pose, &m, &mut p);
        servo_orders += out
            .orders
            .iter()
            .filter(|o| matches!(o, Order::Servos(_)))
            .count();
        robot.apply(&out.orders);
        events.extend(out.events.iter().map(|e| (t, *e)));
        robot.step();
    }
    let interrupted: Vec<_> = events
        .iter()
        .filter_map(|(t, e)| match e {
            Event::Interrupted {
                step,
                retry_ms,
                why,
                ..
            } => Some((*t, *step, *retry_ms, *why)),
            _ => None,
        })
        .collect();
    assert!(!interrupted.is_empty(), "{events:?}");
    let (t, step, retry, why) = interrupted[0];
    assert_eq!(step, 2, "interrupted on its way home, after the servo step");
    assert_eq!(retry, t + 5_000);
    assert!(matches!(why, Interruption::NoPath(_)), "{why:?}");
    // Re-selected no earlier than the retry time, at the same step; the servo step not redone.
    let reselect = events
        .iter()
        .filter_map(|(tt, e)| match e {
            Event::Selected { step, .. } if *tt > t => Some((*tt, *step)),
            _ => None,
        })
        .next()
        .expect("selected again");
    assert!(reselect.0 >= retry);
    assert_eq!(reselect.1, 2);
    assert_eq!(servo_orders, 1);
    assert_eq!(s.score(), 3);
    assert_eq!(robot.pose, Point::new(200, 1000));
}

#[test]
fn the_match_ends_at_90_s() {
    let m = map();
    let mut p = planner();
    let mut s = Strategy::new(&game2015::ACTIONS, big(Colour::Yellow)).unwrap();
    // A tick selects (one flood), the next drives (one A*): one search per tick.
    let out = s.tick(0, game2015::START, &m, &mut p);
    assert!(out.orders.is_empty(), "{:?}", out.orders);
    assert!(matches!(out.events.as_slice(), [Event::Selected { .. }]));
    let out = s.tick(100, game2015::START, &m, &mut p);
    assert!(out.orders.iter().any(|o| matches!(o, Order::Goto(_))));
    let out = s.tick(MATCH_MS, game2015::START, &m, &mut p);
    assert_eq!(out.orders.as_slice(), &[Order::Stop]);
    assert!(out
        .events
        .iter()
        .any(|e| matches!(e, Event::MatchEnd { score: 0 })));
    assert!(out.events.iter().any(|e| matches!(
        e,
        Event::Interrupted {
            why: Interruption::MatchEnd,
            ..
        }
    )));
    // Nothing after the end.
    let out = s.tick(MATCH_MS + 100, game2015::START, &m, &mut p);
    assert!(out.orders.is_empty() && out.events.is_empty());
}

static UNREACHABLE: [ActionDef; 2] = [
    ActionDef {
        name: "in_the_stairs",
        points: 10,
        priority: 0,
        start: Point::new(1500, 1700),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[Step::Wait(100)],
    },
    ActionDef {
        name: "behind_the_opponent",
        points: 10,
        priority: 0,
        start: Point::new(2800, 1000),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[Step::Wait(100)],
    },
];

#[test]
fn unreachable_start_points() {
    let mut m = map();
    let mut p = planner();
    let mut s = Strategy::new(&UNREACHABLE, big(Colour::Yellow)).unwrap();
    // Inside an obstacle: impossible for the whole match.
    assert_eq!(s.check_start_points(&m), 1);
    assert_eq!(s.actions()[0].state, ActionState::Impossible);
    // Cut off by an opponent at the mouth of our start zone: skipped, nothing to do.
    m.set_opponents(&[Circle::new(Point::new(560, 1000), 150)])
        .unwrap();
    assert_eq!(s.select(0, game2015::START, &m, &mut p), None);
    let out = s.tick(0, game2015::START, &m, &mut p);
    assert_eq!(out.events.as_slice(), &[Event::NothingToDo]);
    assert!(out.orders.is_empty());
    // Reported once, not every tick.
    assert!(s.tick(100, game2015::START, &m, &mut p).events.is_empty());
    // The opponent leaves: chosen.
    m.set_opponents(&[]).unwrap();
    assert_eq!(
        s.select(200, game2015::START, &m, &mut p).map(|b| b.0),
        Some(1)
    );
}

fn def(steps: &'static [Step]) -> ActionDef {
    ActionDef {
        name: "a",
        points: 1,
        priority: 0,
        start: Point::new(600, 1000),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps,
    }
}

#[test]
fn malformed_tables_are_refused() {
    const W: &[Step] = &[Step::Wait(1)];
    const OFF: &[Step] = &[Step::Wait(1), Step::Go(Point::new(10, -1))];
    let cases: Vec<(Vec<ActionDef>, TableError)> = vec![
        (vec![def(&[])], TableError::NoSteps(0)),
        (vec![def(&[Step::Wait(1); 17])], TableError::TooManySteps(0)),
        (
            vec![ActionDef {
                earliest_ms: 5,
                latest_ms: 5,
                ..def(W)
            }],
            TableError::BadWindow(0),
        ),
        (
            vec![ActionDef {
                latest_ms: 90_001,
                ..def(W)
            }],
            TableError::BadWindow(0),
        ),
        (
            vec![ActionDef {
                start: Point::new(3001, 0),
                ..def(W)
            }],
            TableError::StartOffTable(0),
        ),
        (vec![def(W), def(OFF)], TableError::StepOffTable(1, 1)),
        (
            vec![def(&[Step::Servos {
                time_ms: 1,
                servos: &[],
            }])],
            TableError::BadServoCount(0, 0),
        ),
        (
            vec![def(&[Step::Servos {
                time_ms: 1,
                servos: &[(9, 0, 0)],
            }])],
            TableError::BadServoId(0, 0, 9),
        ),
        (
            vec![
                def(W),
                ActionDef {
                    name: "b",
                    ..def(W)
                },
                def(W),
            ],
            TableError::DuplicateName(2),
        ),
    ];
    for (table, err) in cases {
        let table: &'static [ActionDef] = Vec::leak(table);
        assert_eq!(check_table(table), Err(err));
        assert_eq!(Strategy::new(table, big(Colour::Yellow)).err(), Some(err));
        assert!(!err.to_string().is_empty());
    }
    let many: &'static [ActionDef] = Vec::leak(
        (0..33)
            .map(|i| ActionDef {
                name: Box::leak(format!("a{i}").into_boxed_str()),
                ..def(W)
            })
            .collect(),
    );
    assert_eq!(
        Strategy::new(many, big(Colour::Yellow)).err(),
        Some(TableError::TooManyActions(33))
    );
    assert_eq!(
        TableError::BadServoId(1, 2, 9).to_string(),
        "action 1, step 2: servo 9 is not a global servo id (10..=159)"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// From any free pose, with any opponent, the choice is the best value over per-action
    /// A* costs (the reference), unreachable actions skipped.
    #[test]
    fn selection_is_the_argmax_over_astar_costs(
        x in 150..2850i32, y in 150..1850i32, ox in 0..3000i32, oy in 0..2000i32, t in 0..90_000u32,
        kd in -5..0i32, kp in 0..200i32, kq in 0..300i32,
    ) {
        let mut m = map();
        m.set_opponents(&[Circle::new(Point::new(ox, oy), 150)]).unwrap();
        let pose = Point::new(x, y);
        prop_assume!(m.blocker_at(pose).is_none());
        let mut cfg = big(Colour::Yellow);
        cfg.weights = Weights { k_distance: kd, k_points: kp, k_priority: kq };
        let mut s = Strategy::new(&game2015::ACTIONS, cfg).unwrap();
        let mut p = planner();
        let got = s.select(t, pose, &m, &mut p);
        let mut expect: Option<(u8, i32)> = None;
        for (i, a) in game2015::ACTIONS.iter().enumerate() {
            if a.robots == Robots::Small || t < a.earliest_ms || t >= a.latest_ms {
                continue;
            }
            let Ok(plan) = p.plan(&m, pose, a.start) else { continue };
            let v = plan.cost_mm() as i32 * kd + i32::from(a.points) * kp + i32::from(a.priority) * kq;
            if expect.is_none_or(|(_, ev)| v > ev) {
                expect = Some((i as u8, v));
            }
        }
        prop_assert_eq!(got.map(|g| (g.0, g.1)), expect);
    }
}

/// Why the robot starts at [`game2015::START`] (200, 1000), the 2015 rules' start zone, and not
/// "near (200, 200)" as the issue puts it: the items the same issue lists in that corner (stands
/// at (90, 150) and (90, 250), cup at (250, 250)) are where the robot's centre cannot be. The
/// items are what the robot goes to, so the real map does not hold them; here they are added as
/// obstacles (footprints as recalled from the 2015 rules: stands Ø 60 mm, cups Ø 95 mm, as
/// squares), inflated by the robot's radius like every obstacle.
#[test]
fn the_start_is_the_rules_zone_not_the_item_corner() {
    let mut m = map();
    let first_item = m.obstacles().len();
    let square = |x: i32, y: i32, d: i32| {
        pathfinding::Rect::new(x - d / 2, y - d / 2, x + d - d / 2, y + d - d / 2)
    };
    let items = [
        square(90, 150, 60),
        square(90, 250, 60),
        square(250, 250, 95),
    ];
    for r in items {
        m.add_obstacle(r).unwrap();
    }
    let corner = Point::new(200, 200);
    // Every one of the three items, inflated by the robot's radius, covers (200, 200).
    for (i, r) in items.iter().enumerate() {
        assert!(
            m.obstacles()[first_item + i].contains(corner),
            "item {i} {r:?}"
        );
    }
    let blocked = m.blocker_at(corner);
    assert!(
        matches!(blocked, Some(pathfinding::Blocker::Obstacle(i)) if usize::from(i) >= first_item),
        "{blocked:?}"
    );
    // The start zone is clear of them (and of the fixed obstacles).
    assert_eq!(m.blocker_at(game2015::START), None);
    assert_eq!(map().blocker_at(game2015::START), None);
    let mut p = planner();
    // As a place to go, (200, 200) among the items is refused with a clear error.
    let err = p.plan(&m, game2015::START, corner).unwrap_err();
    assert!(
        matches!(err, pathfinding::PlanError::TargetInObstacle(q, i) if q == corner && usize::from(i) >= first_item),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        format!(
            "target (200, 200) mm is within the robot's radius of obstacle {}",
            first_item
        )
    );
    // As a start, the planner does not refuse it: a robot found there was pushed, so the plan
    // escapes to the nearest free cell first (`Plan::escape`), straight out of the items.
    let plan = p.plan(&m, corner, Point::new(1300, 600)).unwrap();
    assert!(plan.escape);
    assert!(m.blocker_at(plan.next).is_none());
    // From the rules' zone nothing of the kind: a plain plan.
    assert!(
        !p.plan(&m, game2015::START, Point::new(1300, 600))
            .unwrap()
            .escape
    );
}

/// A table that cannot work is refused naming the action: the name the IA image's build
/// stops with (`game2015`'s `const` check panics with it).
#[test]
fn a_malformed_table_names_its_action() {
    const TABLE: [ActionDef; 2] = [
        ActionDef {
            name: "cup",
            points: 4,
            priority: 0,
            start: Point::new(700, 1170),
            earliest_ms: 0,
            latest_ms: 85_000,
            robots: Robots::Both,
            steps: &[Step::Wait(100)],
        },
        ActionDef {
            name: "never_open",
            points: 4,
            priority: 0,
            start: Point::new(700, 1170),
            earliest_ms: 95_000,
            latest_ms: 99_000,
            robots: Robots::Both,
            steps: &[Step::Wait(100)],
        },
    ];
    let e = check_table(&TABLE).unwrap_err();
    assert_eq!(e, TableError::BadWindow(1));
    assert_eq!(e.action_name(&TABLE), "never_open");
}
