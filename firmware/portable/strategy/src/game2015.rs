//! The 2015 game (Robomovies) for the big robot, yellow side, in `pathfinding::table2015`'s
//! frame. Green plays the same table mirrored ([`Colour::Green`](crate::Colour)).
//!
//! Elements (from the issue; the stands' and cups' positions are the 2015 rules' with Y
//! flipped): clapperboards at y = 0 for x = 320, 920 (ours) and 2380 (ours, on the green
//! side); cups at (910, 1170), (250, 250), (1500, 350); stands at (90, 1800), (850, 1900),
//! (850, 1800), (870, 645), (1300, 600), (1100, 230), (90, 150), (90, 250); the stairs
//! (carpets) around (1250, 1400). Cups and stands go to the start zone, (300, 1000).
//!
//! Start points and drive points are where the robot's centre can be (radius 150 mm): the
//! elements themselves are reached by the grippers, 70-150 mm ahead.
//!
//! The start: the issue puts the start zone "near (200, 200)", but in this frame that corner
//! holds cup (250, 250) and stands (90, 150), (90, 250); the robot starts in the 2015 rules'
//! start zone instead (x 0..400, y 800..1200, between its two walls), at (200, 1000). A robot
//! centred at (200, 200) would stand on all three items: each, inflated by the robot's radius,
//! covers that point (`tests/strategy.rs`, `the_start_is_the_rules_zone_not_the_item_corner`,
//! adds them to the map as obstacles: a plan to (200, 200) is refused as
//! `PlanError::TargetInObstacle`, and a robot found there gets an escape plan).
//!
//! Servos, as global ids (board × 10 + local; board 1 and 2 are the big robot's MF boards):
//! - 10, 11: left / right clapperboard arms (PWM, in the protocol's 0.1 µs: 10000 = 1 ms in,
//!   20000 = 2 ms out; the table once gave them in µs, 1000 and 2000, which the MF boards refuse
//!   `Nack OutOfRange`: the rig's referee found the arms never moved);
//! - 16: cup clamp (AX-12: 300 open, 520 closed);
//! - 17: stand elevator (AX-12: 200 down, 800 up); 18: stand gripper (AX-12: 350 open,
//!   560 closed);
//! - 20, 21: carpet arms (PWM on board 2, the same units).
use crate::table::{check_table, ActionDef, Robots, Step};
use pathfinding::Point;

/// Where the robot starts (centre of the yellow start zone).
pub const START: Point = Point::new(200, 1000);
/// Where cups and stands are dropped.
pub const HOME: Point = Point::new(300, 1000);

const fn p(x: i32, y: i32) -> Point {
    Point::new(x, y)
}

const LEFT_ARM_OUT: Step = Step::Servos {
    time_ms: 400,
    servos: &[(10, 20_000, 0)],
};
const LEFT_ARM_IN: Step = Step::Servos {
    time_ms: 300,
    servos: &[(10, 10_000, 0)],
};
const RIGHT_ARM_OUT: Step = Step::Servos {
    time_ms: 400,
    servos: &[(11, 20_000, 0)],
};
const RIGHT_ARM_IN: Step = Step::Servos {
    time_ms: 300,
    servos: &[(11, 10_000, 0)],
};
const CLAMP_OPEN: Step = Step::Servos {
    time_ms: 300,
    servos: &[(16, 300, 600)],
};
const CLAMP_CLOSE: Step = Step::Servos {
    time_ms: 300,
    servos: &[(16, 520, 600)],
};
const STAND_READY: Step = Step::Servos {
    time_ms: 500,
    servos: &[(17, 200, 800), (18, 350, 500)],
};
const STAND_GRAB: Step = Step::Servos {
    time_ms: 700,
    servos: &[(18, 560, 500), (17, 800, 800)],
};
const STAND_DROP: Step = Step::Servos {
    time_ms: 800,
    servos: &[(17, 200, 800), (18, 350, 500)],
};

/// The big robot's actions.
pub const ACTIONS: [ActionDef; 10] = [
    ActionDef {
        name: "clapperboards_320_920",
        points: 10,
        priority: 2,
        start: p(1000, 200),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(1000, 200)),
            LEFT_ARM_OUT,
            Step::Go(p(200, 200)),
            LEFT_ARM_IN,
        ],
    },
    ActionDef {
        name: "clapperboard_2380",
        points: 5,
        priority: 0,
        start: p(2200, 200),
        earliest_ms: 0,
        latest_ms: 90_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(2200, 200)),
            RIGHT_ARM_OUT,
            Step::Go(p(2560, 200)),
            RIGHT_ARM_IN,
        ],
    },
    ActionDef {
        name: "stands_centre",
        points: 9,
        priority: 3,
        start: p(870, 800),
        earliest_ms: 0,
        latest_ms: 80_000,
        robots: Robots::Big,
        steps: &[
            Step::Go(p(870, 800)),
            STAND_READY,
            Step::Go(p(870, 740)),
            STAND_GRAB,
            Step::Go(p(1300, 750)),
            STAND_READY,
            Step::Go(p(1300, 700)),
            STAND_GRAB,
            Step::Go(p(1100, 420)),
            STAND_READY,
            Step::Go(p(1100, 340)),
            STAND_GRAB,
            Step::Go(HOME),
            STAND_DROP,
        ],
    },
    ActionDef {
        name: "stands_corner",
        points: 4,
        priority: 0,
        start: p(300, 450),
        earliest_ms: 0,
        latest_ms: 80_000,
        robots: Robots::Big,
        steps: &[
            Step::Go(p(300, 450)),
            STAND_READY,
            Step::Go(p(240, 330)),
            STAND_GRAB,
            Step::Go(p(240, 220)),
            STAND_GRAB,
            Step::Go(HOME),
            STAND_DROP,
        ],
    },
    ActionDef {
        name: "stands_top",
        points: 6,
        priority: 0,
        start: p(300, 1650),
        earliest_ms: 0,
        latest_ms: 80_000,
        robots: Robots::Big,
        steps: &[
            Step::Go(p(300, 1650)),
            STAND_READY,
            Step::Go(p(240, 1780)),
            STAND_GRAB,
            Step::Go(p(700, 1800)),
            STAND_READY,
            Step::Go(p(760, 1820)),
            STAND_GRAB,
            Step::Go(HOME),
            STAND_DROP,
        ],
    },
    ActionDef {
        name: "cup_910_1170",
        points: 4,
        priority: 1,
        start: p(700, 1170),
        earliest_ms: 0,
        latest_ms: 85_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(700, 1170)),
            CLAMP_OPEN,
            Step::Go(p(770, 1170)),
            CLAMP_CLOSE,
            Step::Go(HOME),
            CLAMP_OPEN,
        ],
    },
    ActionDef {
        name: "cup_250_250",
        points: 4,
        priority: 0,
        start: p(420, 420),
        earliest_ms: 0,
        latest_ms: 85_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(420, 420)),
            CLAMP_OPEN,
            Step::Go(p(350, 350)),
            CLAMP_CLOSE,
            Step::Go(HOME),
            CLAMP_OPEN,
        ],
    },
    ActionDef {
        name: "cup_1500_350",
        points: 4,
        priority: 0,
        start: p(1500, 520),
        earliest_ms: 0,
        latest_ms: 85_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(1500, 520)),
            CLAMP_OPEN,
            Step::Go(p(1500, 450)),
            CLAMP_CLOSE,
            Step::Go(HOME),
            CLAMP_OPEN,
        ],
    },
    ActionDef {
        name: "carpets",
        points: 8,
        priority: 0,
        start: p(1250, 1230),
        earliest_ms: 20_000,
        latest_ms: 88_000,
        robots: Robots::Both,
        steps: &[
            Step::Go(p(1250, 1230)),
            Step::Servos {
                time_ms: 500,
                servos: &[(20, 20_000, 0), (21, 20_000, 0)],
            },
            Step::Wait(300),
            Step::Servos {
                time_ms: 400,
                servos: &[(20, 10_000, 0), (21, 10_000, 0)],
            },
        ],
    },
    ActionDef {
        name: "popcorn_dispensers",
        points: 4,
        priority: 0,
        start: p(300, 1800),
        earliest_ms: 0,
        latest_ms: 85_000,
        robots: Robots::Small,
        steps: &[Step::Go(p(300, 1800)), CLAMP_OPEN, CLAMP_CLOSE],
    },
];

// A malformed table fails the build here, naming the action at fault (`evaluation panicked:
// <name>`; `cargo test -p strategy` says what is wrong with it).
const _: () = match check_table(&ACTIONS) {
    Ok(()) => (),
    Err(e) => panic!("{}", e.action_name(&ACTIONS)),
};
