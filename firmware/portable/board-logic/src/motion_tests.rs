//! Host tests of the MF board's motion part: bus orders answered `Ack`/`Nack`, reports queued
//! for the `Poll`, the loop closed through the `emulators` chassis with time stepped by hand.

use std::vec::Vec;

use bus_protocol::{
    Ack, Address, Decoder, Goto, Instruction, Message, MotionState, MotionStatus, MoveStraight,
    Nack, NackCode, PidLoop, Poll, RotateTo, SetPidGains, SetPose, SetSpeedLimits, Stop,
};
use emulators::chassis::{Chassis, ChassisConfig, GroundPose};

use crate::mf::*;
use crate::test_util::{bytes_of, mf};

const PERIOD_US: u64 = 2_000;

/// Feeds one frame from the IA; returns the decoded answer, if any.
fn send(board: &mut MfBoard, dst: Address, msg: impl Into<Message>, now: u64) -> Vec<Message> {
    let mut out = Vec::new();
    for b in bytes_of(Address::IA, dst, msg) {
        if let Some(a) = board.on_bus_byte(b, now).answer {
            let mut dec = Decoder::new();
            out.extend(dec.events(&a).map(|f| f.unwrap().message));
        }
    }
    out
}

fn ack(i: Instruction) -> Vec<Message> {
    std::vec![Ack {
        instruction: i.code()
    }
    .into()]
}

fn nack(i: Instruction, error: NackCode) -> Vec<Message> {
    std::vec![Nack {
        instruction: i.code(),
        error
    }
    .into()]
}

/// The board, closed through a chassis model at `start`, on a hand-stepped clock.
struct Loop {
    board: MfBoard,
    chassis: Chassis,
    now_us: u64,
    /// Every report the IA polled, with the time of the poll.
    polled: Vec<(u64, Message)>,
}

impl Loop {
    fn new(x: f64, y: f64, theta: f64) -> Loop {
        let mut board = MfBoard::new(mf(1), MfConfig::DEFAULT);
        let set = SetPose {
            x_mm: x as i16,
            y_mm: y as i16,
            theta_mrad: (theta * 1000.0) as i16,
        };
        assert_eq!(send(&mut board, mf(1), set, 0), ack(Instruction::SetPose));
        let chassis = Chassis::new(
            ChassisConfig::default(),
            GroundPose {
                x_mm: x,
                y_mm: y,
                theta_rad: theta,
            },
        );
        Loop {
            board,
            chassis,
            now_us: 0,
            polled: Vec::new(),
        }
    }

    /// One control period; the IA polls every 10 ms.
    fn tick(&mut self) {
        self.now_us += PERIOD_US;
        self.chassis.step(self.now_us);
        let (l, r) = self.chassis.encoder_counts();
        let d = self.board.motion_step(self.now_us, l, r);
        self.chassis.set_duty(d.left.into(), d.right.into());
        if self.now_us % 10_000 == 0 {
            let now = self.now_us;
            for m in send(&mut self.board, mf(1), Poll { budget: 8 }, now) {
                if !matches!(m, Message::NothingToSend(_)) {
                    self.polled.push((now, m));
                }
            }
        }
    }

    fn run_for(&mut self, us: u64) {
        let end = self.now_us + us;
        while self.now_us < end {
            self.tick();
        }
    }

    fn states(&self) -> Vec<MotionState> {
        self.polled
            .iter()
            .filter_map(|(_, m)| match m {
                Message::MotionStatus(MotionStatus { state }) => Some(*state),
                _ => None,
            })
            .collect()
    }

    fn poses(&self) -> Vec<(u64, bus_protocol::PoseReport)> {
        self.polled
            .iter()
            .filter_map(|(t, m)| match m {
                Message::PoseReport(p) => Some((*t, *p)),
                _ => None,
            })
            .collect()
    }
}

#[test]
fn default_motion_config_is_valid() {
    assert!(MotionPart::new(motion::Config::DEFAULT).is_ok());
}

#[test]
fn goto_is_acked_driven_and_reported() {
    let mut l = Loop::new(1000.0, 700.0, 0.0);
    let goto = Goto {
        x_mm: 2000,
        y_mm: 700,
    };
    assert_eq!(send(&mut l.board, mf(1), goto, 0), ack(Instruction::Goto));
    l.run_for(4_000_000);
    assert_eq!(
        l.states(),
        [MotionState::Moving, MotionState::Arrived],
        "one status per state change"
    );
    let poses = l.poses();
    // 1 m at 0.5 m/s, 1 m/s²: 2.5 s of moving, a pose every 100 ms, one on arrival.
    assert!(
        (24..=27).contains(&poses.len()),
        "{} pose reports: {poses:?}",
        poses.len()
    );
    for w in poses.windows(2).take(poses.len() - 2) {
        let dt = w[1].0 - w[0].0;
        assert!(
            (POSE_REPORT_INTERVAL_US - 10_000..=POSE_REPORT_INTERVAL_US + 10_000).contains(&dt),
            "pose reports {dt} µs apart"
        );
    }
    let last = poses.last().unwrap().1;
    assert_eq!((last.x_mm, last.y_mm), (2000, 700), "arrival pose reported");
    let p = l.board.motion().controller().pose();
    assert!((p.x_mm - 2000.0).hypot(p.y_mm - 700.0) < 1.0, "{p:?}");
    let t = l.chassis.pose();
    assert!((t.x_mm - 2000.0).hypot(t.y_mm - 700.0) < 2.0, "{t:?}");
}

#[test]
fn rotate_and_straight_and_stop() {
    let mut l = Loop::new(1500.0, 1000.0, 0.0);
    let rot = RotateTo { theta_mrad: 1571 };
    assert_eq!(
        send(&mut l.board, mf(1), rot, 0),
        ack(Instruction::RotateTo)
    );
    l.run_for(2_000_000);
    let p = l.board.motion().controller().pose();
    assert!((p.theta_rad - 1.571).abs() < 0.005, "{p:?}");
    let straight = MoveStraight { distance_mm: -300 };
    assert_eq!(
        send(&mut l.board, mf(1), straight, l.now_us),
        ack(Instruction::MoveStraight)
    );
    l.run_for(3_000_000);
    let p = l.board.motion().controller().pose();
    assert!(
        (p.x_mm - 1500.0).abs() < 1.0 && (p.y_mm - 700.0).abs() < 1.0,
        "{p:?}"
    );
    // A broadcast Stop is not answered, and stops.
    let goto = Goto {
        x_mm: 1500,
        y_mm: 1500,
    };
    send(&mut l.board, mf(1), goto, l.now_us);
    l.run_for(500_000);
    assert!(send(&mut l.board, Address::BROADCAST, Stop {}, l.now_us).is_empty());
    l.run_for(1_000_000);
    assert_eq!(
        l.board.motion().controller().state(),
        motion::MotionState::Idle
    );
    assert_eq!(l.states().last(), Some(&MotionState::Idle));
}

#[test]
fn targets_outside_the_table_are_refused_and_change_nothing() {
    let mut l = Loop::new(200.0, 1000.0, core::f64::consts::PI);
    for (msg, i) in [
        (
            Message::from(Goto {
                x_mm: 3001,
                y_mm: 100,
            }),
            Instruction::Goto,
        ),
        (
            Goto {
                x_mm: 100,
                y_mm: -1,
            }
            .into(),
            Instruction::Goto,
        ),
        // Heading π from x = 200: 201 mm back... forward ends at x = -1.
        (
            MoveStraight { distance_mm: 201 }.into(),
            Instruction::MoveStraight,
        ),
        (RotateTo { theta_mrad: 3200 }.into(), Instruction::RotateTo),
        (
            SetPose {
                x_mm: 3500,
                y_mm: 0,
                theta_mrad: 0,
            }
            .into(),
            Instruction::SetPose,
        ),
    ] {
        assert_eq!(
            send(&mut l.board, mf(1), msg.clone(), 0),
            nack(i, NackCode::OutOfRange),
            "{msg}"
        );
    }
    l.run_for(200_000);
    assert!(l.polled.is_empty(), "nothing moved: {:?}", l.polled);
    assert_eq!(
        l.board.motion().controller().state(),
        motion::MotionState::Idle
    );
}

#[test]
fn nonsense_limits_and_gains_are_refused() {
    let mut board = MfBoard::new(mf(1), MfConfig::DEFAULT);
    let zero = SetSpeedLimits {
        linear_mm_s: 0,
        angular_mrad_s: 3000,
    };
    assert_eq!(
        send(&mut board, mf(1), zero, 0),
        nack(Instruction::SetSpeedLimits, NackCode::OutOfRange)
    );
    assert_eq!(board.motion().controller().config().max_speed_mm_s, 500.0);
    let ok = SetSpeedLimits {
        linear_mm_s: 300,
        angular_mrad_s: 2000,
    };
    assert_eq!(
        send(&mut board, mf(1), ok, 0),
        ack(Instruction::SetSpeedLimits)
    );
    assert_eq!(board.motion().controller().config().max_speed_mm_s, 300.0);
    let negative = SetPidGains {
        pid: PidLoop::LeftSpeed,
        kp: -1,
        ki: 0,
        kd: 0,
    };
    assert_eq!(
        send(&mut board, mf(1), negative, 0),
        nack(Instruction::SetPidGains, NackCode::OutOfRange)
    );
    let outer = SetPidGains {
        pid: PidLoop::Distance,
        kp: 65536,
        ki: 0,
        kd: 0,
    };
    assert_eq!(
        send(&mut board, mf(1), outer, 0),
        nack(Instruction::SetPidGains, NackCode::NotSupported)
    );
    let wheels = SetPidGains {
        pid: PidLoop::RightSpeed,
        kp: 262,
        ki: 5243,
        kd: 0,
    };
    assert_eq!(
        send(&mut board, mf(1), wheels, 0),
        ack(Instruction::SetPidGains)
    );
    assert!((board.motion().controller().config().wheel_ki - 0.08).abs() < 1e-4);
}

#[test]
fn driving_into_a_wall_is_reported_blocked() {
    // 150 mm footprint: the robot touches the east wall at x = 2850.
    let mut l = Loop::new(2500.0, 1000.0, 0.0);
    let goto = Goto {
        x_mm: 3000,
        y_mm: 1000,
    };
    assert_eq!(send(&mut l.board, mf(1), goto, 0), ack(Instruction::Goto));
    let mut contact = None;
    let mut blocked = None;
    while l.now_us < 5_000_000 && blocked.is_none() {
        l.tick();
        if contact.is_none() {
            contact = l.chassis.wall_contact().map(|c| c.since_us);
        }
        if l.states().last() == Some(&MotionState::Blocked) {
            blocked = Some(l.now_us);
        }
    }
    let (contact, blocked) = (contact.expect("wall reached"), blocked.expect("blocked"));
    assert!(
        blocked - contact <= 200_000,
        "blocked reported {} ms after contact",
        (blocked - contact) / 1000
    );
    assert!(matches!(
        l.poses().last(),
        Some((_, p)) if p.x_mm >= 2840
    ));
}
