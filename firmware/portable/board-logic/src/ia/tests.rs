//! The IA board against the real MF and power state machines on a simulated 1 Mbaud wire,
//! the MF driving the rig's chassis model: whole matches on the host.
use std::collections::VecDeque;
use std::vec::Vec;

use bus_protocol::{Address, Decoder, Frame, Message};
use emulators::chassis::{Chassis, ChassisConfig, GroundPose};
use pathfinding::Planner50;
use strategy::{Colour, Robot};

use super::lifecycle::{strategy_from_pot, POT_HYSTERESIS};
use super::*;
use crate::master::MasterEvent;
use crate::mf::{duty_units, MfBoard, MfConfig};
use crate::power::{PowerBoard, PowerConfig};
use crate::test_util::{mf, NoAx12, NoPwm};

const CHAR: u64 = 10;

// ---- The lifecycle alone ----

fn panel(jack: bool) -> Panel {
    Panel {
        jack_inserted: jack,
        big_robot: true,
        ..Panel::default()
    }
}

#[test]
fn the_potentiometer_picks_a_third_and_holds_it_near_a_boundary() {
    assert_eq!(strategy_from_pot(0, None), 0);
    assert_eq!(strategy_from_pot(1364, None), 0);
    assert_eq!(strategy_from_pot(1366, None), 1);
    assert_eq!(strategy_from_pot(2731, None), 2);
    assert_eq!(strategy_from_pot(4095, None), 2);
    assert_eq!(strategy_from_pot(u16::MAX, None), 2);
    // Just past the boundary, a re-latch keeps the previous choice; far past it, it changes.
    assert_eq!(strategy_from_pot(1366 + POT_HYSTERESIS - 2, Some(0)), 0);
    assert_eq!(strategy_from_pot(1366 + POT_HYSTERESIS + 2, Some(0)), 1);
    assert_eq!(strategy_from_pot(1366 - POT_HYSTERESIS + 2, Some(1)), 1);
    assert_eq!(strategy_from_pot(1000, Some(1)), 0);
}

fn run_steps(l: &mut Lifecycle, t: u64, p: &Panel, ready: bool) -> Vec<Step> {
    let mut out = Vec::new();
    for _ in 0..5 {
        match l.step(t, p, ready, 89_500_000) {
            Step::Nothing => break,
            s => out.push(s),
        }
    }
    out
}

#[test]
fn a_jack_pulled_before_the_boards_are_ready_starts_the_match_when_they_are() {
    let mut l = Lifecycle::new();
    assert_eq!(
        run_steps(&mut l, 0, &panel(true), false),
        [Step::Phase(Phase::WaitingForBoards)]
    );
    assert!(run_steps(&mut l, 10, &panel(false), false).is_empty());
    assert_eq!(l.phase(), Phase::WaitingForBoards);
    let s = run_steps(&mut l, 70_010, &panel(false), true);
    assert_eq!(s, [Step::Start]);
    assert_eq!(l.started_at_us(), Some(70_010));
    assert_eq!(l.late_us(), 70_000);
    assert_eq!(l.latched().map(|l| l.robot), Some(Robot::Big));
}

#[test]
fn a_jack_absent_at_boot_must_be_inserted_before_a_pull_counts() {
    let mut l = Lifecycle::new();
    run_steps(&mut l, 0, &panel(false), true);
    assert_eq!(l.phase(), Phase::WaitingForJack);
    assert!(run_steps(&mut l, 10, &panel(false), true).is_empty());
    let s = run_steps(&mut l, 20, &panel(true), true);
    assert!(matches!(s[..], [Step::Latched(_)]), "{s:?}");
    assert_eq!(l.phase(), Phase::Ready);
    let mut green = panel(true);
    green.colour = Colour::Green;
    // A colour changed after the jack is in counts only once the push button is pressed.
    assert!(run_steps(&mut l, 30, &green, true).is_empty());
    green.push_button = true;
    let s = run_steps(&mut l, 40, &green, true);
    assert!(
        matches!(
            s[..],
            [Step::Latched(Latched {
                colour: Colour::Green,
                ..
            })]
        ),
        "{s:?}"
    );
    assert_eq!(run_steps(&mut l, 50, &panel(false), true), [Step::Start]);
    assert_eq!(l.late_us(), 0);
    assert!(run_steps(&mut l, 89_500_049, &panel(false), true).is_empty());
    assert_eq!(
        run_steps(&mut l, 89_500_050, &panel(false), true),
        [Step::End(EndReason::Time)]
    );
    assert_eq!(l.phase(), Phase::Ended);
    // Nothing restarts it.
    assert!(run_steps(&mut l, 90_000_000, &panel(true), true).is_empty());
    assert!(run_steps(&mut l, 90_000_010, &panel(false), true).is_empty());
}

#[test]
fn the_leds_show_the_phase_and_a_fault() {
    let mut l = Lifecycle::new();
    let p = panel(true);
    assert_eq!(l.leds(&p), Leds(1));
    run_steps(&mut l, 0, &p, true);
    assert_eq!(l.leds(&p), Leds(1 << 3));
    run_steps(&mut l, 1, &panel(false), true);
    assert_eq!(l.leds(&p), Leds(1 << 4));
    l.end(2, EndReason::Estop);
    assert_eq!(l.leds(&p), Leds((1 << 5) | Leds::FAULT));
    let test = Panel { button2: true, ..p };
    assert_eq!(l.leds(&test), Leds(Leds::ALL));
}

// ---- The whole robot on a wire ----

/// What the IA did, with times.
#[derive(Default)]
struct Rec {
    sent: Vec<Vec<u8>>,
    events: Vec<(u64, MatchEvent)>,
    absent: Vec<(u64, Address)>,
    now: u64,
}

impl MasterIo for Rec {
    fn send(&mut self, bytes: &[u8]) {
        self.sent.push(bytes.to_vec());
    }
    fn event(&mut self, event: MasterEvent) {
        if let MasterEvent::Absent { address, at_us, .. } = event {
            self.absent.push((at_us, address));
        }
    }
}

impl IaIo for Rec {
    fn match_event(&mut self, at_us: u64, event: MatchEvent) {
        self.events.push((at_us, event));
    }
}

/// The robot: IA, MF 1 on the chassis, the power board; one wire.
struct Robot_ {
    ia: IaBoard,
    planner: std::boxed::Box<Planner50>,
    mf: MfBoard,
    power: PowerBoard,
    chassis: Chassis,
    io: Rec,
    /// Bytes in flight: (end time, sender, byte).
    wire: VecDeque<(u64, u8, u8)>,
    busy_until: u64,
    /// Every frame on the wire, decoded (end time, frame).
    frames: Vec<(u64, Frame)>,
    decoder: Decoder,
    /// The MF board has been unplugged.
    mf_gone: bool,
    /// Ground truth every 10 ms: (t, pose).
    track: Vec<(u64, GroundPose)>,
}

impl Robot_ {
    fn new() -> Self {
        let start = GroundPose {
            x_mm: 200.0,
            y_mm: 1000.0,
            theta_rad: 0.0,
        };
        let mut chassis = Chassis::new(ChassisConfig::default(), start);
        chassis.step(0);
        let mf = MfBoard::with_motion(mf(1), MfConfig::DEFAULT, motion::Config::DEFAULT).unwrap();
        Robot_ {
            ia: IaBoard::new(IaConfig::DEFAULT),
            planner: std::boxed::Box::new(Planner50::new()),
            mf,
            power: PowerBoard::new(PowerConfig::DEFAULT),
            chassis,
            io: Rec::default(),
            wire: VecDeque::new(),
            busy_until: 0,
            frames: Vec::new(),
            decoder: Decoder::new(),
            mf_gone: false,
            track: Vec::new(),
        }
    }

    fn put(&mut self, at: u64, sender: u8, bytes: &[u8]) {
        let mut t = at.max(self.busy_until);
        for &b in bytes {
            self.wire.push_back((t + CHAR, sender, b));
            t += CHAR;
        }
        self.busy_until = t;
    }

    /// Runs to `end` µs; `panel_at` gives the panel at each time.
    fn run(
        &mut self,
        end: u64,
        panel_at: impl Fn(u64) -> Panel,
        mut hook: impl FnMut(&mut Self, u64),
    ) {
        let mut t = self.io.now;
        let mut next_control = t - t % 2_000 + 2_000;
        let mut next_battery = t;
        while t < end {
            hook(self, t);
            self.ia.set_panel(panel_at(t));
            while self.wire.front().is_some_and(|(e, _, _)| *e <= t) {
                let (e, sender, byte) = self.wire.pop_front().unwrap();
                for f in self.decoder.events(&[byte]).flatten() {
                    self.frames.push((e, f));
                }
                if sender != 0 {
                    self.io.now = e;
                    self.ia.on_byte(byte, e, &mut self.io);
                    continue;
                }
                if !self.mf_gone {
                    if let Some(a) = self.mf.on_bus_byte(byte, e).answer {
                        self.put(e + 20, 1, &a);
                    }
                }
                if let Some(a) = self.power.on_bus_byte(byte, e).answer {
                    self.put(e + 20, 0x10, &a);
                }
            }
            if t >= next_control {
                self.chassis.step(t);
                let (l, r) = self.chassis.encoder_counts();
                let d = self.mf.motion_step(t, l, r);
                let full = f64::from(io_link::DUTY_FULL_SCALE);
                let on = self.power.outputs().mosfet_on;
                let k = if on { 1.0 } else { 0.0 };
                self.chassis.set_duty(
                    k * f64::from(duty_units(d.left)) / full,
                    k * f64::from(duty_units(d.right)) / full,
                );
                let _ = self.mf.check_bus_idle(t);
                self.mf.poll(t, &mut NoPwm, &mut NoAx12);
                if t % 10_000 == 0 {
                    self.track.push((t, self.chassis.pose()));
                }
                next_control += 2_000;
            }
            if t >= next_battery {
                let counts = self.power.config().battery.counts_for(16_000);
                self.power.on_battery_adc(counts, t);
                let _ = self.power.tick(t);
                next_battery += 10_000;
            }
            self.io.now = t;
            let before = self.io.sent.len();
            self.ia.poll(t, &mut self.planner, &mut self.io);
            let sent: Vec<Vec<u8>> = self.io.sent[before..].to_vec();
            for bytes in sent {
                self.put(t, 0, &bytes);
            }
            let next = [
                self.ia.next_deadline_us(),
                self.wire.front().map(|(e, _, _)| *e),
                Some(next_control),
                Some(next_battery),
            ]
            .into_iter()
            .flatten()
            .min()
            .unwrap();
            t = next.max(t + 1);
        }
        self.io.now = t;
    }

    fn ended(&self) -> Option<(u64, EndReason, u16)> {
        self.io.events.iter().find_map(|(t, e)| match e {
            MatchEvent::Ended { why, score } => Some((*t, *why, *score)),
            _ => None,
        })
    }

    fn broadcasts(&self, after: u64) -> Vec<(u64, &'static str)> {
        self.frames
            .iter()
            .filter(|(t, f)| *t >= after && f.dst == Address::BROADCAST)
            .map(|(t, f)| (*t, f.message.instruction().name()))
            .collect()
    }

    fn pose_at(&self, t: u64) -> GroundPose {
        self.track
            .iter()
            .rev()
            .find(|(at, _)| *at <= t)
            .map(|(_, p)| *p)
            .unwrap()
    }
}

/// Jack inserted from boot, pulled at `pull_us`.
fn jack_pulled_at(pull_us: u64) -> impl Fn(u64) -> Panel {
    move |t| panel(t < pull_us)
}

#[test]
fn a_whole_match_starts_at_the_pull_plays_and_stops_before_90_s() {
    let mut r = Robot_::new();
    r.run(93_000_000, jack_pulled_at(1_000_000), |_, _| {});
    let ev = &r.io.events;
    let started = ev
        .iter()
        .find_map(|(t, e)| matches!(e, MatchEvent::Started { .. }).then_some(*t))
        .expect("started");
    assert!((1_000_000..1_001_000).contains(&started), "{started}");
    // The start pose went to MF 1 before, acknowledged; MatchStart after.
    let pose = r
        .frames
        .iter()
        .find(|(_, f)| matches!(f.message, Message::SetPose(_)))
        .expect("SetPose");
    assert!(pose.0 < started && pose.1.dst == mf(1));
    let (end_t, why, score) = r.ended().expect("ended");
    assert_eq!(why, EndReason::Time);
    assert!((started + 89_500_000..started + 89_501_000).contains(&end_t));
    let b = r.broadcasts(end_t);
    assert_eq!(
        b.iter().map(|(_, n)| *n).collect::<Vec<_>>(),
        ["Stop", "MatchEnd"],
        "{b:?}"
    );
    // It left the start area and did something worth points.
    let far = r.track.iter().any(|(_, p)| p.x_mm > 600.0);
    assert!(far, "never left the start zone");
    let done = ev
        .iter()
        .filter(|(_, e)| matches!(e, MatchEvent::Action(strategy::Event::Done { .. })))
        .count();
    assert!(done >= 2 && score > 0, "done {done}, score {score}");
    // Nothing moves after the rules' 90 s (the chassis's ground truth).
    let at90 = r.pose_at(started + 90_000_000);
    let last = r.pose_at(93_000_000);
    let moved = (last.x_mm - at90.x_mm).hypot(last.y_mm - at90.y_mm);
    assert!(moved < 1.0, "moved {moved} mm after 90 s");
    // And no order to move went out after the end.
    assert!(
        !r.frames
            .iter()
            .any(|(t, f)| *t > end_t
                && matches!(f.message, Message::Goto(_) | Message::MoveServos(_)))
    );
    assert_eq!(r.ia.leds(), Leds(1 << 5));
}

#[test]
fn an_estop_mid_match_ends_it_at_the_next_poll_and_the_wheels_stop() {
    let mut r = Robot_::new();
    let press = 20_000_000;
    r.run(25_000_000, jack_pulled_at(500_000), |r, t| {
        if t >= press && r.power.estop() == bus_protocol::EstopState::Released {
            r.power.on_estop(true, t);
        }
    });
    let (end_t, why, _) = r.ended().expect("ended");
    assert_eq!(why, EndReason::Estop);
    // One poll cycle (10 ms) and the answer's wire time.
    assert!(
        end_t - press <= 11_000,
        "{} µs after the press",
        end_t - press
    );
    assert!(r.broadcasts(end_t).iter().any(|(_, n)| *n == "Stop"));
    assert_eq!(r.ia.leds(), Leds((1 << 5) | Leds::FAULT));
    let a = r.pose_at(press + 1_000_000);
    let b = r.pose_at(25_000_000);
    assert!((b.x_mm - a.x_mm).hypot(b.y_mm - a.y_mm) < 1.0);
}

#[test]
fn a_motion_board_lost_mid_match_ends_it_safe_and_says_which() {
    let mut r = Robot_::new();
    let unplug = 15_000_000;
    r.run(17_000_000, jack_pulled_at(500_000), |r, t| {
        if t >= unplug {
            r.mf_gone = true;
        }
    });
    let (end_t, why, _) = r.ended().expect("ended");
    assert_eq!(why, EndReason::BoardLost(mf(1)));
    // Three missed polls: within 40 ms.
    assert!(end_t - unplug <= 40_000, "{}", end_t - unplug);
    assert!(r.io.absent.iter().any(|(_, a)| *a == mf(1)));
    assert!(r.broadcasts(end_t).iter().any(|(_, n)| *n == "Stop"));
}

#[test]
fn without_a_jack_nothing_is_ordered_and_the_master_only_polls() {
    let mut r = Robot_::new();
    r.run(2_000_000, |_| panel(false), |_, _| {});
    assert_eq!(r.ia.lifecycle().phase(), Phase::WaitingForJack);
    assert!(r.frames.iter().all(|(_, f)| matches!(
        f.message,
        Message::Poll(_)
            | Message::NothingToSend(_)
            | Message::MotionStatus(_)
            | Message::PoseReport(_)
            | Message::BatteryReport(_)
    )));
    assert_eq!(r.ia.leds(), Leds(1 << 2));
}
