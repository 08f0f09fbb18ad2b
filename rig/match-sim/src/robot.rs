//! Our robot: the MF board's own code closed through the rig's chassis plant, and the IA's end
//! of the bus between that board and the brain. Nothing here moves, regulates or dead-reckons:
//! it only wires existing crates.
//!
//! - **The motion board** is `board_logic::mf::MfBoard`, the MF firmware's state machine (its
//!   bus slave and its `motion::Controller`: the Goto, the cascade PID, the odometry, the
//!   blocked detection), with `motion::Config::DEFAULT`, at bus address MF 1.
//! - **The chassis** is `emulators::chassis::Chassis` with `ChassisConfig::default()`, the
//!   rig's plant (motors, propulsion wheels, encoder wheels, the table's borders).
//! - **Wired as the MF firmware wires them** (`firmware/mf/src/main.rs`) and as the rig feeds
//!   a QEMU board its chassis (`rig/scenario/src/chassis_plant.rs`): every control period
//!   (`period_s`, 2 ms) the chassis is stepped to now, its two encoder counters go to
//!   [`MfBoard::motion_step`], and the duties it returns, in the drive outputs' 1/10000
//!   (`duty_units`, `io_link::DUTY_FULL_SCALE`), are applied with `Chassis::set_duty`.
//! - **The bus, from the IA's side**: the start pose is sent as `SetPose`, the brain's orders
//!   as `Goto` and `Stop` frames, byte by byte into the board's bus slave, whose answer is
//!   checked (`Ack`); every poll cycle (`POLL_CYCLE_US`, 10 ms) the board is polled
//!   (`Poll { budget: MAX_POLL_BUDGET }`) and the IA keeps what it is told: the last
//!   `MotionStatus` and the last `PoseReport` (queued by the board every 100 ms while moving,
//!   and on arrival or blocking). That pose is the only one the brain sees. The wire itself
//!   is ideal (no latency, no loss): frames are delivered at the time they are sent.
//! - `MoveServos` orders are not sent: no servo is modelled.
use board_logic::mf::{duty_units, MfBoard, MfConfig};
use bus_protocol::timing::{MAX_POLL_BUDGET, POLL_CYCLE_US};
use bus_protocol::{
    Address, Decoder, Frame, Goto, Message, MotionState, MotionStatus, Poll, PoseReport, SetPose,
    Stop,
};
use emulators::chassis::{Chassis, ChassisConfig, GroundPose};
use pathfinding::Point;
use strategy::Order;

/// The motion board's bus address: MF 1, the big robot's first MF board (the game's servos
/// 10..=18 are on it too, 20 and 21 on MF 2; no servo is modelled here).
pub const MOTION_BOARD: Address = match Address::multi_function(1) {
    Ok(a) => a,
    Err(_) => panic!("MF 1 is a valid address"),
};

/// What the IA heard from the motion board at one poll: a `MotionStatus`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateChange {
    /// When it was polled (µs since the start).
    pub t_us: u64,
    /// The state reported.
    pub state: MotionState,
    /// The pose the IA holds after that poll (the board sends one with `Arrived` and
    /// `Blocked`).
    pub told: PoseReport,
    /// The chassis's ground truth then.
    pub truth: GroundPose,
}

impl StateChange {
    /// [`told`](Self::told)'s position.
    pub fn told_point(&self) -> Point {
        Point::new(self.told.x_mm.into(), self.told.y_mm.into())
    }

    /// [`truth`](Self::truth)'s position, rounded to the mm.
    pub fn truth_point(&self) -> Point {
        ground_point(self.truth)
    }
}

/// A ground-truth position rounded to the mm.
fn ground_point(p: GroundPose) -> Point {
    Point::new(p.x_mm.round() as i32, p.y_mm.round() as i32)
}

/// Our robot: the MF board driving the chassis model, seen from the IA over the bus.
#[derive(Debug, Clone)]
pub struct OurRobot {
    board: MfBoard,
    chassis: Chassis,
    period_us: u64,
    /// Time of the last control step (µs since the start).
    now_us: u64,
    next_poll_us: u64,
    told_state: MotionState,
    told_pose: PoseReport,
    changes: Vec<StateChange>,
}

/// The board refused the start pose (or its configuration): the robot cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// `motion::Config::DEFAULT` was refused.
    #[error("{0}")]
    Config(#[from] motion::ConfigError),
    /// The board did not acknowledge the start `SetPose`.
    #[error("the motion board answered the start SetPose with {0}")]
    SetPose(String),
}

impl OurRobot {
    /// The robot at rest at `start` heading `theta_rad`: the chassis there, and the board's
    /// odometry set to it by a `SetPose` (mm and mrad, as the wire carries it).
    pub fn new(start: Point, theta_rad: f64) -> Result<OurRobot, RobotError> {
        let config = motion::Config::DEFAULT;
        let board = MfBoard::with_motion(MOTION_BOARD, MfConfig::DEFAULT, config)?;
        let (Ok(x_mm), Ok(y_mm)) = (i16::try_from(start.x), i16::try_from(start.y)) else {
            return Err(RobotError::SetPose(format!(
                "nothing: {start:?} does not fit a SetPose"
            )));
        };
        let pose = GroundPose {
            x_mm: x_mm.into(),
            y_mm: y_mm.into(),
            theta_rad,
        };
        let mut chassis = Chassis::new(ChassisConfig::default(), pose);
        // The first call sets the model's time origin.
        chassis.step(0);
        let set = SetPose {
            x_mm,
            y_mm,
            theta_mrad: (theta_rad * 1000.0).round() as i16,
        };
        let mut robot = OurRobot {
            board,
            chassis,
            period_us: (f64::from(config.period_s) * 1e6).round() as u64,
            now_us: 0,
            next_poll_us: u64::from(POLL_CYCLE_US),
            told_state: MotionState::Idle,
            told_pose: PoseReport {
                x_mm: set.x_mm,
                y_mm: set.y_mm,
                theta_mrad: set.theta_mrad,
            },
            changes: Vec::new(),
        };
        robot.send(set).map_err(RobotError::SetPose)?;
        // The first control step only sets the odometry's count origin.
        robot.control_step(0);
        Ok(robot)
    }

    /// Sends the brain's order to the board now, as the IA would: `Goto` and `Stop`
    /// unicast; `MoveServos` is not sent (no servo is modelled). `Err` holds what the board
    /// answered instead of `Ack`.
    pub fn order(&mut self, order: &Order) -> Result<(), String> {
        match order {
            Order::Goto(p) => {
                let (Ok(x_mm), Ok(y_mm)) = (i16::try_from(p.x), i16::try_from(p.y)) else {
                    return Err(format!("nothing: ({}, {}) does not fit a Goto", p.x, p.y));
                };
                self.send(Goto { x_mm, y_mm })
            }
            Order::Stop => self.send(Stop {}),
            Order::Servos(_) => Ok(()),
        }
    }

    /// Runs the control periods up to `t_us` (µs since the start), polling the board every
    /// poll cycle.
    pub fn run_until(&mut self, t_us: u64) {
        while self.now_us + self.period_us <= t_us {
            let t = self.now_us + self.period_us;
            self.control_step(t);
            self.now_us = t;
            if t >= self.next_poll_us {
                self.poll(t);
                self.next_poll_us += u64::from(POLL_CYCLE_US);
            }
        }
    }

    /// The last pose the board reported (what the IA was told).
    pub fn told_pose(&self) -> PoseReport {
        self.told_pose
    }

    /// [`told_pose`](Self::told_pose)'s position, for the brain.
    pub fn told_point(&self) -> Point {
        Point::new(self.told_pose.x_mm.into(), self.told_pose.y_mm.into())
    }

    /// The last motion state the board reported.
    pub fn told_state(&self) -> MotionState {
        self.told_state
    }

    /// The `MotionStatus` reports polled since the last call, in order.
    pub fn take_changes(&mut self) -> Vec<StateChange> {
        std::mem::take(&mut self.changes)
    }

    /// The chassis's ground-truth position, rounded to the mm.
    pub fn truth_point(&self) -> Point {
        ground_point(self.chassis.pose())
    }

    /// The motion board (its controller: `board().motion().controller()`).
    pub fn board(&self) -> &MfBoard {
        &self.board
    }

    /// The chassis model.
    pub fn chassis(&self) -> &Chassis {
        &self.chassis
    }

    /// Time of the last control step (µs since the start).
    pub fn now_us(&self) -> u64 {
        self.now_us
    }

    /// One control period at `t_us`, as the MF firmware's idle loop runs it.
    fn control_step(&mut self, t_us: u64) {
        self.chassis.step(t_us);
        let (left, right) = self.chassis.encoder_counts();
        let drive = self.board.motion_step(t_us, left, right);
        let full = f64::from(io_link::DUTY_FULL_SCALE);
        self.chassis.set_duty(
            f64::from(duty_units(drive.left)) / full,
            f64::from(duty_units(drive.right)) / full,
        );
    }

    /// Feeds one frame from the IA to the board at the current time; returns its answer.
    fn exchange(&mut self, message: impl Into<Message>) -> Result<Vec<Message>, String> {
        let frame = Frame::new(Address::IA, MOTION_BOARD, message);
        let bytes = frame.to_bytes().map_err(|e| format!("{e:?}"))?;
        let mut answer = Vec::new();
        for b in bytes {
            if let Some(a) = self.board.on_bus_byte(b, self.now_us).answer {
                let mut decoder = Decoder::new();
                for f in decoder.events(&a) {
                    answer.push(f.map_err(|e| format!("a broken frame ({e:?})"))?.message);
                }
            }
        }
        Ok(answer)
    }

    /// Sends an order; `Ok` if the board acknowledged it.
    fn send(&mut self, message: impl Into<Message>) -> Result<(), String> {
        match self.exchange(message)?.as_slice() {
            [Message::Ack(_)] => Ok(()),
            [] => Err("nothing".to_string()),
            other => Err(other
                .iter()
                .map(|m| m.to_string())
                .collect::<Vec<_>>()
                .join(", ")),
        }
    }

    /// Polls the board and keeps what it says.
    fn poll(&mut self, t_us: u64) {
        // The wire is ideal: the board's answer is whole frames, which always decode.
        let Ok(answer) = self.exchange(Poll {
            budget: MAX_POLL_BUDGET,
        }) else {
            return;
        };
        let mut states = Vec::new();
        for m in answer {
            match m {
                Message::MotionStatus(MotionStatus { state }) => {
                    self.told_state = state;
                    states.push(state);
                }
                Message::PoseReport(p) => self.told_pose = p,
                _ => {}
            }
        }
        for state in states {
            self.changes.push(StateChange {
                t_us,
                state,
                told: self.told_pose,
                truth: self.chassis.pose(),
            });
        }
    }
}
