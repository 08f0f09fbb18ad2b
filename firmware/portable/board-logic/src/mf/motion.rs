//! The MF board's motion part: the bus's motion orders on [`motion::Controller`], and the
//! reports it queues for the IA (`PoseReport`, `MotionStatus`).
//!
//! The firmware calls [`MfBoard::motion_step`] every control period (the controller's
//! [`motion::Config::period_s`]) with the two encoder counters and applies the two duties it
//! returns; the bus slave (`bus.rs`) hands the motion orders to [`MfBoard::motion_order`].
//!
//! **Rules (decisions).**
//! - `Goto`, `RotateTo`, `MoveStraight`, `Stop`, `SetPose`, `SetSpeedLimits`,
//!   `SetAccelLimits` and `SetPidGains` addressed to this board are answered `Ack`, or `Nack`
//!   and changed nothing: `OutOfRange` for a `Goto` target or a `MoveStraight` end point
//!   outside the table, a `SetPose` outside it, a heading outside `-3142..=3142` mrad, and
//!   limits or gains that [`motion::Config::validate`] refuses (zero speed or acceleration);
//!   `NotSupported` for the gains of the outer loops (`Distance`, `Rotation`: their law is the
//!   saturated square root, which has no gains). The two wheel loops share one set of gains:
//!   `SetPidGains` of `LeftSpeed` or `RightSpeed` sets both. A broadcast `Stop` stops without
//!   an answer.
//! - A `MotionStatus` is queued whenever the state (idle, moving, arrived, blocked) changes,
//!   seen after an order and after every control step; a `PoseReport` with it when the robot
//!   arrives or is blocked, and every [`POSE_REPORT_INTERVAL_US`] while it moves. Both go out
//!   at the next `Poll`, in the order queued.
use bus_protocol::{
    Message, MotionState as WireState, MotionStatus, NackCode, PidLoop, PoseReport,
};
use motion::{Config, ConfigError, Controller, Drive, MotionState, Order, Pose};

use super::{MfBoard, Report};

/// Interval of the `PoseReport`s queued while the robot moves (µs): 10 a second, the IA's
/// path planner re-plans every 100 ms.
pub const POSE_REPORT_INTERVAL_US: u64 = 100_000;

/// Largest heading accepted in `RotateTo` and `SetPose` (mrad): π rounded.
pub const THETA_MAX_MRAD: i16 = 3142;

/// The motion controller and what the IA was last told about it.
#[derive(Debug, Clone)]
pub struct MotionPart {
    ctrl: Controller,
    reported: WireState,
    last_pose_us: u64,
}

impl MotionPart {
    /// The controller with `config` (validated: the error names the field).
    pub fn new(config: Config) -> Result<Self, ConfigError> {
        Ok(MotionPart {
            ctrl: Controller::new(config)?,
            reported: WireState::Idle,
            last_pose_us: 0,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.ctrl
    }
}

/// The wire's motion state for the controller's.
pub fn wire_state(state: MotionState) -> WireState {
    match state {
        MotionState::Idle => WireState::Idle,
        MotionState::Moving => WireState::Moving,
        MotionState::Arrived => WireState::Arrived,
        MotionState::Blocked(_) => WireState::Blocked,
    }
}

/// The pose as the wire carries it: mm and mrad, rounded, saturated to `i16`.
pub fn pose_report(pose: Pose) -> PoseReport {
    let r = |v: f32| libm::roundf(v).clamp(i16::MIN as f32, i16::MAX as f32) as i16;
    PoseReport {
        x_mm: r(pose.x_mm),
        y_mm: r(pose.y_mm),
        theta_mrad: r(motion::wrap_angle(pose.theta_rad) * 1000.0),
    }
}

/// A duty (fraction of the battery voltage) in the 1/10000 units of the drive outputs
/// (`-10000..=10000`, rounded; NaN gives 0).
pub fn duty_units(duty: f32) -> i16 {
    let d = if duty.is_nan() {
        0.0
    } else {
        duty.clamp(-1.0, 1.0)
    };
    libm::roundf(d * 10_000.0) as i16
}

fn q16(v: i32) -> f32 {
    v as f32 / 65536.0
}

impl MfBoard {
    /// The motion part.
    pub fn motion(&self) -> &MotionPart {
        &self.motion
    }

    /// One control period at `now_us`: odometry and loops from the encoder counters, reports
    /// queued; returns the motor duties to apply at once.
    pub fn motion_step(&mut self, now_us: u64, left_count: i32, right_count: i32) -> Drive {
        let drive = self.motion.ctrl.step(left_count, right_count);
        self.note_motion(now_us);
        drive
    }

    /// Queues `MotionStatus` (and a pose on arrival or blocking) if the state changed, and a
    /// pose when one is due while moving.
    fn note_motion(&mut self, now_us: u64) {
        let state = wire_state(self.motion.ctrl.state());
        let pose = Report::Pose(pose_report(self.motion.ctrl.pose()));
        if state != self.motion.reported {
            self.motion.reported = state;
            self.queue(Report::Motion(MotionStatus { state }));
            if matches!(state, WireState::Arrived | WireState::Blocked) {
                self.queue(pose);
            }
            self.motion.last_pose_us = now_us;
        } else if state == WireState::Moving
            && now_us.saturating_sub(self.motion.last_pose_us) >= POSE_REPORT_INTERVAL_US
        {
            self.motion.last_pose_us = now_us;
            self.queue(pose);
        }
    }

    /// Applies a motion order; `None` if `msg` is not one.
    pub(super) fn motion_order(
        &mut self,
        msg: &Message,
        now_us: u64,
    ) -> Option<Result<(), NackCode>> {
        let result = match msg {
            Message::Goto(g) => self.order(Order::Goto {
                x_mm: g.x_mm.into(),
                y_mm: g.y_mm.into(),
            }),
            Message::RotateTo(r) => {
                if !(-THETA_MAX_MRAD..=THETA_MAX_MRAD).contains(&r.theta_mrad) {
                    Err(NackCode::OutOfRange)
                } else {
                    self.order(Order::Rotate {
                        theta_rad: f32::from(r.theta_mrad) / 1000.0,
                    })
                }
            }
            Message::MoveStraight(m) => {
                let pose = self.motion.ctrl.pose();
                let d = f32::from(m.distance_mm);
                let (sin, cos) = motion::trig::sin_cos(pose.theta_rad);
                let (x, y) = (pose.x_mm + d * cos, pose.y_mm + d * sin);
                if self.inside_table(x, y) {
                    self.order(Order::Straight { distance_mm: d })
                } else {
                    Err(NackCode::OutOfRange)
                }
            }
            Message::Stop(_) => self.order(Order::Stop),
            Message::SetPose(p) => {
                let (x, y) = (f32::from(p.x_mm), f32::from(p.y_mm));
                if !self.inside_table(x, y)
                    || !(-THETA_MAX_MRAD..=THETA_MAX_MRAD).contains(&p.theta_mrad)
                {
                    Err(NackCode::OutOfRange)
                } else {
                    self.motion
                        .ctrl
                        .set_pose(Pose::new(x, y, f32::from(p.theta_mrad) / 1000.0));
                    Ok(())
                }
            }
            other => match configured(*self.motion.ctrl.config(), other)? {
                Ok(new) => self
                    .motion
                    .ctrl
                    .reconfigure(new)
                    .map_err(|_| NackCode::OutOfRange),
                Err(nack) => Err(nack),
            },
        };
        if result.is_ok() {
            self.note_motion(now_us);
        }
        Some(result)
    }

    fn inside_table(&self, x: f32, y: f32) -> bool {
        let c = self.motion.ctrl.config();
        (0.0..=c.table_x_mm).contains(&x) && (0.0..=c.table_y_mm).contains(&y)
    }

    fn order(&mut self, order: Order) -> Result<(), NackCode> {
        self.motion
            .ctrl
            .command(order)
            .map_err(|_| NackCode::OutOfRange)
    }
}

/// The configuration an order sets, from `c`: `SetSpeedLimits`, `SetAccelLimits`, and
/// `SetPidGains` of a wheel loop (both wheels share their gains); `Err(NotSupported)` for the
/// gains of the outer loops; `None` for messages that configure nothing. Not validated: the
/// controller refuses what [`Config::validate`] refuses. The rig's motion judge folds the
/// orders a board acknowledged through it, to know the limits in force.
pub fn configured(c: Config, m: &Message) -> Option<Result<Config, NackCode>> {
    Some(Ok(match m {
        Message::SetSpeedLimits(l) => Config {
            max_speed_mm_s: l.linear_mm_s.into(),
            max_rot_speed_rad_s: f32::from(l.angular_mrad_s) / 1000.0,
            ..c
        },
        Message::SetAccelLimits(l) => Config {
            max_accel_mm_s2: l.linear_mm_s2.into(),
            max_rot_accel_rad_s2: f32::from(l.angular_mrad_s2) / 1000.0,
            ..c
        },
        Message::SetPidGains(g) => match g.pid {
            PidLoop::LeftSpeed | PidLoop::RightSpeed => Config {
                wheel_kp: q16(g.kp),
                wheel_ki: q16(g.ki),
                wheel_kd: q16(g.kd),
                ..c
            },
            _ => return Some(Err(NackCode::NotSupported)),
        },
        _ => return None,
    }))
}
