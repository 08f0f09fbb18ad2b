//! # Match simulation
//!
//! Plays one robot's strategy through a whole 90 s match on the host, with the IA's own
//! portable crates (`strategy`, `pathfinding`) ticked every 100 ms as on the board:
//!
//! - **our robot** is the robot's own motion control driving the rig's chassis plant (see
//!   [`robot`]): the MF board's firmware logic (`board_logic::mf::MfBoard` and its
//!   `motion::Controller`, `motion::Config::DEFAULT`: Goto, cascade PID, odometry, blocked
//!   detection) runs every 2 ms on the encoder counts of `emulators::chassis::Chassis`
//!   (`ChassisConfig::default()`: motors, wheels, encoder wheels, the table's borders), whose
//!   motors take the duties it returns. The brain's `Goto` and `Stop` reach the board as bus
//!   frames; the IA polls the board every 10 ms, and the brain is given the pose the board
//!   reports (`PoseReport`: its odometry, every 100 ms while moving and on arrival or
//!   blocking), never the ground truth. The strategy takes no motion state: it decides a
//!   waypoint is reached from that reported pose (15 mm), and a stuck move by its own
//!   timeout; the board's `MotionStatus` reports (arrived, blocked, idle) are logged and
//!   counted;
//! - **the opponent** is scripted: from its start zone it drives legs between points of the
//!   table, each leg's end, speed and pause drawn from the seed (SplitMix64), ignoring us
//!   (and going through us: it is not part of the chassis's physics). The brain sees its
//!   position every tick (a perfect beacon);
//! - **outputs**, in the output directory: `actions.log` (every selection, step, order and
//!   interruption, and the motion board's reports with the chassis's ground truth, with match
//!   time) and `match.svg` (the table, its obstacles inflated and not, the game elements, our
//!   track as the chassis drove it and as the board reported it, the waypoints we were sent
//!   to, the opponent's track).
//!
//! Same seed, same files, byte for byte: nothing depends on host time or hash order.
use bus_protocol::MotionState;
use pathfinding::{table2015, Circle, Map, Planner50, Point, Resolution};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use strategy::{game2015, Colour, Config, Event, Order, Robot, Strategy, MATCH_MS};

pub mod robot;
mod svg;

pub use robot::{OurRobot, RobotError, StateChange};

/// Our robot's radius (the big robot), mm.
pub const ROBOT_RADIUS: i32 = 150;
/// The opponent's radius, mm.
pub const OPPONENT_RADIUS: i32 = 150;
/// Brain period, ms (the seed's 100 ms re-planning).
pub const TICK_MS: u32 = 100;
/// Outer step of the simulation, ms: the opponent moves, our robot's control periods
/// (`motion::Config::DEFAULT.period_s`, 2 ms) run up to the step's end, and the IA polls the
/// motion board (every 10 ms, the bus's poll cycle).
pub const PHYSICS_MS: u32 = 10;

/// What to simulate.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Seed of the opponent's script.
    pub seed: u64,
    /// Our colour.
    pub colour: Colour,
    /// Whether there is an opponent at all.
    pub opponent: bool,
    /// Where to write `actions.log` and `match.svg` (created if missing).
    pub out_dir: PathBuf,
}

/// A simulation that could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The output directory could not be created or written.
    #[error("cannot write {path}: {source}")]
    Output {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The strategy's table was refused.
    #[error("the action table is malformed: {0}")]
    Table(#[from] strategy::TableError),
    /// The map could not be built.
    #[error("the map cannot be built: {0}")]
    Map(#[from] pathfinding::MapError),
    /// Our robot could not be built.
    #[error("our robot cannot be built: {0}")]
    Robot(#[from] RobotError),
}

/// What a match gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MatchResult {
    /// Points scored.
    pub score: u16,
    /// Actions done, in order.
    pub done: Vec<&'static str>,
    /// Interruptions (failed moves).
    pub interruptions: usize,
    /// `Stop` orders sent.
    pub stops: usize,
    /// The motion board's `MotionStatus Arrived` reports, in order.
    pub arrivals: Vec<Arrival>,
    /// `MotionStatus Blocked` reports from the motion board.
    pub blocked: usize,
    /// Closest distance between the two robots' centres (our chassis's ground truth), mm.
    pub closest_mm: i32,
    /// 100 ms ticks during which the robots overlapped (centres closer than the radii).
    pub contact_ticks: usize,
    /// The log written to `actions.log`.
    pub log: String,
    /// Our robot's position at every tick, as the motion board last reported it (the pose
    /// the brain was given).
    pub track: Vec<Point>,
    /// Our robot's position at every tick, the chassis's ground truth (rounded to the mm).
    pub truth_track: Vec<Point>,
    /// The opponent's position at every tick (empty without opponent).
    pub opponent_track: Vec<Point>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// An arrival the motion board reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrival {
    /// When the IA polled it, ms.
    pub t_ms: u32,
    /// The last `Goto` sent before it.
    pub target: Point,
    /// The pose the board reported with it (its odometry, mm).
    pub told: Point,
    /// The chassis's ground truth then (rounded to the mm).
    pub truth: Point,
}

pub use emulators::rng::SplitMix64;

/// The scripted opponent.
#[derive(Debug, Clone)]
struct Opponent {
    x: f64,
    y: f64,
    rng: SplitMix64,
    leg: Option<(f64, f64, f64)>, // target x, y, speed
    pause_until_ms: u32,
}

/// Where the opponent's legs end (yellow frame; mirrored with us).
const OPPONENT_POINTS: [(i32, i32); 8] = [
    (2200, 600),
    (1500, 700),
    (1500, 1150),
    (900, 600),
    (2400, 400),
    (1800, 1100),
    (1200, 1000),
    (2600, 1500),
];

impl Opponent {
    fn new(seed: u64, colour: Colour) -> Opponent {
        let mut rng = SplitMix64::new(seed);
        let start = colour.apply(Point::new(2800, 1000));
        let pause = rng.range(0, 2000);
        Opponent {
            x: f64::from(start.x),
            y: f64::from(start.y),
            rng,
            leg: None,
            pause_until_ms: pause,
        }
    }

    fn pose(&self) -> Point {
        Point::new(self.x.round() as i32, self.y.round() as i32)
    }

    fn step(&mut self, now_ms: u32, dt: f64, colour: Colour) {
        if now_ms < self.pause_until_ms {
            return;
        }
        let (tx, ty, v) = match self.leg {
            Some(l) => l,
            None => {
                let (px, py) =
                    OPPONENT_POINTS[self.rng.range(0, OPPONENT_POINTS.len() as u32) as usize];
                let p = colour.apply(Point::new(px, py));
                let v = f64::from(self.rng.range(300, 550));
                let l = (f64::from(p.x), f64::from(p.y), v);
                self.leg = Some(l);
                l
            }
        };
        let (dx, dy) = (tx - self.x, ty - self.y);
        let d = dx.hypot(dy);
        let step = v * dt;
        if d <= step {
            self.x = tx;
            self.y = ty;
            self.leg = None;
            self.pause_until_ms = now_ms + self.rng.range(300, 2500);
        } else {
            self.x += dx / d * step;
            self.y += dy / d * step;
        }
    }
}

/// Match time as the log prints it: `ss.mmm s`.
fn stamp(ms: u32) -> String {
    format!("{:>2}.{:03} s", ms / 1000, ms % 1000)
}

fn write(path: &Path, text: &str) -> Result<(), SimError> {
    std::fs::write(path, text).map_err(|source| SimError::Output {
        path: path.to_path_buf(),
        source,
    })
}

/// Plays the match and writes its files.
pub fn run(config: &SimConfig) -> Result<MatchResult, SimError> {
    std::fs::create_dir_all(&config.out_dir).map_err(|source| SimError::Output {
        path: config.out_dir.clone(),
        source,
    })?;
    let colour = config.colour;
    let mut map: Map = table2015::map(Resolution::Mm50, ROBOT_RADIUS)?;
    let mut planner: Box<Planner50> = Box::new(Planner50::new());
    let mut brain = Strategy::new(&game2015::ACTIONS, Config::new(Robot::Big, colour))?;
    let impossible = brain.check_start_points(&map);
    let start = colour.apply(game2015::START);
    let heading = if colour == Colour::Yellow {
        0.0
    } else {
        std::f64::consts::PI
    };
    let mut robot = OurRobot::new(start, heading)?;
    let mut opp = Opponent::new(config.seed, colour);

    let mut log = String::new();
    let _ = writeln!(
        log,
        "# match-sim seed {} colour {:?} opponent {} (radius {} mm, ours {} mm, 50 mm grid)",
        config.seed, colour, config.opponent, OPPONENT_RADIUS, ROBOT_RADIUS
    );
    if impossible > 0 {
        let _ = writeln!(
            log,
            "  0.000 s {impossible} action(s) impossible: start point in an obstacle"
        );
    }
    let mut track = Vec::new();
    let mut truth_track = Vec::new();
    let mut opp_track = Vec::new();
    let mut waypoints = Vec::new();
    let mut last_goto = start;
    let mut result = MatchResult {
        score: 0,
        done: Vec::new(),
        interruptions: 0,
        stops: 0,
        arrivals: Vec::new(),
        blocked: 0,
        closest_mm: i32::MAX,
        contact_ticks: 0,
        log: String::new(),
        track: Vec::new(),
        truth_track: Vec::new(),
        opponent_track: Vec::new(),
        files: Vec::new(),
    };
    let dt = f64::from(PHYSICS_MS) / 1000.0;
    let mut now = 0u32;
    let mut next_tick = 0u32;
    while now <= MATCH_MS {
        if now == next_tick {
            next_tick += TICK_MS;
            // What the IA was told, and where the chassis really is.
            let pose = robot.told_point();
            let truth = robot.truth_point();
            let o = opp.pose();
            track.push(pose);
            truth_track.push(truth);
            if config.opponent {
                opp_track.push(o);
                let _ = map.set_opponents(&[Circle::new(o, OPPONENT_RADIUS)]);
                let d = truth.dist(o) as i32;
                result.closest_mm = result.closest_mm.min(d);
                if d < ROBOT_RADIUS + OPPONENT_RADIUS {
                    result.contact_ticks += 1;
                }
            }
            let out = brain.tick(now, pose, &map, &mut planner);
            let stamp = stamp(now);
            for e in &out.events {
                let name = |i: u8| brain.actions()[usize::from(i)].def.name;
                let line = match *e {
                    Event::Selected {
                        action,
                        value,
                        cost_mm,
                        step,
                    } => format!(
                        "select {} (value {value}, A* cost {cost_mm} mm, from step {step})",
                        name(action)
                    ),
                    Event::StepDone { action, step } => {
                        format!("{} step {step} done", name(action))
                    }
                    Event::Done { action, points } => {
                        result.done.push(name(action));
                        format!("done {} +{points} (score {})", name(action), brain.score())
                    }
                    Event::Interrupted {
                        action,
                        step,
                        why,
                        retry_ms,
                    } => {
                        result.interruptions += 1;
                        format!(
                            "interrupted {} at step {step}: {why:?}; waiting until {}.{:03} s",
                            name(action),
                            retry_ms / 1000,
                            retry_ms % 1000
                        )
                    }
                    Event::NothingToDo => "nothing left to do".to_string(),
                    Event::MatchEnd { score } => format!("match end, score {score}"),
                };
                let _ = writeln!(log, "{stamp} {line}");
            }
            for order in &out.orders {
                let line = match order {
                    Order::Goto(p) => {
                        waypoints.push(*p);
                        last_goto = *p;
                        format!("goto ({}, {}) from ({}, {})", p.x, p.y, pose.x, pose.y)
                    }
                    Order::Stop => {
                        result.stops += 1;
                        format!(
                            "stop at ({}, {}), opponent at ({}, {})",
                            pose.x, pose.y, o.x, o.y
                        )
                    }
                    Order::Servos(m) => format!("servos {m}"),
                };
                let _ = writeln!(log, "{stamp}   {line}");
                if let Err(answer) = robot.order(order) {
                    let _ = writeln!(log, "{stamp}   refused by the motion board: {answer}");
                }
            }
        }
        robot.run_until(u64::from(now + PHYSICS_MS) * 1000);
        for c in robot.take_changes() {
            let what = match c.state {
                MotionState::Arrived => {
                    result.arrivals.push(Arrival {
                        t_ms: (c.t_us / 1000) as u32,
                        target: last_goto,
                        told: c.told_point(),
                        truth: c.truth_point(),
                    });
                    "arrived"
                }
                MotionState::Blocked => {
                    result.blocked += 1;
                    "blocked"
                }
                MotionState::Idle => "idle",
                // Follows every order: implied by the order's line.
                MotionState::Moving => continue,
            };
            let _ = writeln!(
                log,
                "{}   motion board {what} at ({}, {}) · chassis at ({}, {})",
                stamp((c.t_us / 1000) as u32),
                c.told.x_mm,
                c.told.y_mm,
                c.truth_point().x,
                c.truth_point().y
            );
        }
        if config.opponent {
            opp.step(now, dt, colour);
        }
        now += PHYSICS_MS;
    }
    result.score = brain.score();
    let _ = writeln!(
        log,
        "# score {} · actions done {} · interruptions {} · stops {} · arrivals {} · blocked {} · closest approach {} mm · contact ticks {}",
        result.score,
        result.done.len(),
        result.interruptions,
        result.stops,
        result.arrivals.len(),
        result.blocked,
        if result.closest_mm == i32::MAX { -1 } else { result.closest_mm },
        result.contact_ticks
    );
    let log_path = config.out_dir.join("actions.log");
    write(&log_path, &log)?;
    let svg_path = config.out_dir.join("match.svg");
    write(
        &svg_path,
        &svg::render(
            &map,
            colour,
            &svg::Tracks {
                told: &track,
                truth: &truth_track,
                opponent: &opp_track,
                waypoints: &waypoints,
            },
            &brain,
        ),
    )?;
    result.log = log;
    result.track = track;
    result.truth_track = truth_track;
    result.opponent_track = opp_track;
    result.files = vec![log_path, svg_path];
    Ok(result)
}
