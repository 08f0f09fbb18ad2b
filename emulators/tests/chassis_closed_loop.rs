//! Closed loop on the host: the motion controller (`motion`, the firmware's crate) driving the
//! chassis model at the controller's period (`Config::DEFAULT`, 500 Hz), on virtual time: the issue's goto-square,
//! goto-uturn and goto-wall with its numbers (final odometry distance to each target < 1 mm,
//! overshoot < 5 mm, time within 10 % of the trapezoid's, ground truth against odometry
//! bounded with slip off, blocked within 200 ms of contact), and the SVG of each run.
//!
//! The theoretical time of a leg is the trapezoid of its rotation (from the heading to the
//! target's bearing, at `max_rot_speed`/`max_rot_accel`) plus the trapezoid of its distance (at
//! `max_speed`/`max_accel`): rotate, then drive. The controller starts driving once the
//! angular error is below the threshold, so a leg with a turn may take a little less.
use emulators::chassis::{svg, Chassis, ChassisConfig, GroundPose};
use motion::{loops::trapezoid_time, Config, Controller, MotionState, Order, Pose};

struct Rig {
    ctl: Controller,
    chassis: Chassis,
    now_us: u64,
    period_us: u64,
    /// The chassis's start pose, for the picture.
    start: GroundPose,
    truth: Vec<(f64, f64)>,
    odo: Vec<(f64, f64)>,
}

#[derive(Debug)]
struct Leg {
    /// Time from the order to `Arrived` (s).
    time_s: f64,
    /// Odometry pose at the end.
    end: Pose,
    /// Largest distance past the target along the leg's direction (odometry / ground truth, mm).
    overshoot_odo: f64,
    overshoot_truth: f64,
    /// Largest ground truth vs odometry distance during the leg (mm).
    max_truth_vs_odo: f64,
}

impl Rig {
    fn new(cfg: ChassisConfig, start: Pose) -> Rig {
        let config = Config::DEFAULT;
        let mut ctl = Controller::new(config).unwrap();
        ctl.set_pose(start);
        let start = GroundPose {
            x_mm: start.x_mm.into(),
            y_mm: start.y_mm.into(),
            theta_rad: start.theta_rad.into(),
        };
        let chassis = Chassis::new(cfg, start);
        let mut rig = Rig {
            ctl,
            chassis,
            start,
            now_us: 0,
            period_us: (config.period_s * 1e6).round() as u64,
            truth: Vec::new(),
            odo: Vec::new(),
        };
        rig.tick();
        rig
    }

    fn tick(&mut self) {
        self.chassis.step(self.now_us);
        let (l, r) = self.chassis.encoder_counts();
        let d = self.ctl.step(l, r);
        self.chassis.set_duty(d.left.into(), d.right.into());
        let t = self.chassis.pose();
        self.truth.push((t.x_mm, t.y_mm));
        let p = self.ctl.pose();
        self.odo.push((p.x_mm.into(), p.y_mm.into()));
        self.now_us += self.period_us;
    }

    fn truth_vs_odo(&self) -> f64 {
        let t = self.chassis.pose();
        let p = self.ctl.pose();
        (t.x_mm - f64::from(p.x_mm)).hypot(t.y_mm - f64::from(p.y_mm))
    }

    /// Runs `order` until `Arrived` (panics after 20 s), then 0.3 s more of holding.
    fn leg(&mut self, order: Order, target: (f64, f64)) -> Leg {
        self.leg_observed(order, target, |_| {})
    }

    /// [`leg`](Self::leg), calling `each` after every control period.
    fn leg_observed(
        &mut self,
        order: Order,
        target: (f64, f64),
        mut each: impl FnMut(&Rig),
    ) -> Leg {
        let start = self.ctl.pose();
        let (sx, sy) = (f64::from(start.x_mm), f64::from(start.y_mm));
        let len = (target.0 - sx).hypot(target.1 - sy).max(1e-9);
        let u = ((target.0 - sx) / len, (target.1 - sy) / len);
        self.ctl.command(order).unwrap();
        let t0 = self.now_us;
        let mut arrived_at = None;
        let mut over_odo = 0.0f64;
        let mut over_truth = 0.0f64;
        let mut max_err = 0.0f64;
        let hold_us = 300_000;
        loop {
            self.tick();
            each(self);
            let p = self.ctl.pose();
            let t = self.chassis.pose();
            over_odo = over_odo
                .max((f64::from(p.x_mm) - target.0) * u.0 + (f64::from(p.y_mm) - target.1) * u.1);
            over_truth = over_truth.max((t.x_mm - target.0) * u.0 + (t.y_mm - target.1) * u.1);
            max_err = max_err.max(self.truth_vs_odo());
            match (self.ctl.state(), arrived_at) {
                (MotionState::Arrived, None) => arrived_at = Some(self.now_us),
                (MotionState::Blocked(r), _) => panic!("blocked ({r:?}) at {:?}", self.ctl.pose()),
                _ => {}
            }
            if let Some(a) = arrived_at {
                if self.now_us - a >= hold_us {
                    break;
                }
            }
            assert!(
                self.now_us - t0 < 20_000_000,
                "no arrival in 20 s: {:?}",
                self.ctl.telemetry()
            );
        }
        Leg {
            time_s: (arrived_at.unwrap() - t0) as f64 * 1e-6,
            end: self.ctl.pose(),
            overshoot_odo: over_odo,
            overshoot_truth: over_truth,
            max_truth_vs_odo: max_err,
        }
    }
}

const SQUARE: [(f64, f64); 4] = [
    (2000.0, 700.0),
    (2000.0, 1700.0),
    (1000.0, 1700.0),
    (1000.0, 700.0),
];

fn theoretical_time(from: Pose, to: (f64, f64)) -> f64 {
    let c = Config::DEFAULT;
    let (dx, dy) = (to.0 - f64::from(from.x_mm), to.1 - f64::from(from.y_mm));
    let turn = motion::wrap_angle(dy.atan2(dx) as f32 - from.theta_rad);
    let dist = dx.hypot(dy) as f32;
    f64::from(
        trapezoid_time(turn, c.max_rot_speed_rad_s, c.max_rot_accel_rad_s2)
            + trapezoid_time(dist, c.max_speed_mm_s, c.max_accel_mm_s2),
    )
}

fn check_leg(name: &str, leg: &Leg, target: (f64, f64), theory_s: f64) {
    let miss = (f64::from(leg.end.x_mm) - target.0).hypot(f64::from(leg.end.y_mm) - target.1);
    println!(
        "{name}: to ({:.0}, {:.0}) in {:.3} s (trapezoid {:.3} s, {:+.1} %), odometry miss {:.4} mm, \
         overshoot odometry {:.4} mm / ground truth {:.4} mm, ground truth vs odometry <= {:.4} mm",
        target.0,
        target.1,
        leg.time_s,
        theory_s,
        (leg.time_s / theory_s - 1.0) * 100.0,
        miss,
        leg.overshoot_odo,
        leg.overshoot_truth,
        leg.max_truth_vs_odo
    );
    assert!(miss < 1.0, "{name}: odometry {miss} mm from the target");
    assert!(
        leg.overshoot_odo < 5.0,
        "{name}: overshoot {} mm (odometry)",
        leg.overshoot_odo
    );
    assert!(
        leg.overshoot_truth < 5.0,
        "{name}: overshoot {} mm (truth)",
        leg.overshoot_truth
    );
    let ratio = leg.time_s / theory_s;
    assert!(
        (0.9..=1.1).contains(&ratio),
        "{name}: {} s vs trapezoid {theory_s} s",
        leg.time_s
    );
    // Slip off: the odometry only differs from the ground truth by counts and step rounding.
    assert!(
        leg.max_truth_vs_odo < 1.0,
        "{name}: truth vs odometry {} mm",
        leg.max_truth_vs_odo
    );
}

/// Writes the run's SVG under the test's temp dir; returns its text.
fn write_svg(rig: &Rig, name: &str, targets: &[(f64, f64)]) -> String {
    let text = svg::render(&svg::Picture {
        table_x_mm: 3000.0,
        table_y_mm: 2000.0,
        robot_radius_mm: ChassisConfig::default().robot_radius_mm,
        obstacles: &[],
        traces: &[
            svg::Trace {
                label: "ground truth",
                colour: "steelblue",
                stroke: svg::Stroke::Solid,
                points: &rig.truth,
            },
            svg::Trace {
                label: "odometry",
                colour: "darkorange",
                stroke: svg::Stroke::Dashed,
                points: &rig.odo,
            },
        ],
        waypoints: targets,
        start: Some(rig.start),
        end: Some(rig.chassis.pose()),
    });
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chassis-closed-loop");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.svg"));
    std::fs::write(&path, &text).unwrap();
    println!("{name}: picture at {}", path.display());
    std::fs::read_to_string(&path).unwrap()
}

/// The points of the polyline labelled `label` in an SVG from `svg::render`.
fn polyline(svg_text: &str, label: &str) -> Vec<(f64, f64)> {
    let start = svg_text
        .find(&format!(r#"data-label="{label}""#))
        .unwrap_or_else(|| panic!("no trace {label}"));
    let rest = &svg_text[start..];
    let p = rest.find(r#"points=""#).unwrap() + 8;
    let end = rest[p..].find('"').unwrap();
    rest[p..p + end]
        .split_whitespace()
        .map(|xy| {
            let (x, y) = xy.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

fn assert_picture(svg_text: &str, targets: &[(f64, f64)]) {
    assert_eq!(svg_text.matches(r#"class="target""#).count(), targets.len());
    for label in ["ground truth", "odometry"] {
        let pts = polyline(svg_text, label);
        assert!(pts.len() > 100, "{label}: {} points", pts.len());
        for t in targets {
            let near = pts
                .iter()
                .map(|p| (p.0 - t.0).hypot(p.1 - t.1))
                .fold(f64::MAX, f64::min);
            assert!(near < 1.0, "{label} passes {near} mm from target {t:?}");
        }
    }
}

#[test]
fn goto_square() {
    let start = Pose::new(1000.0, 700.0, 0.0);
    let mut rig = Rig::new(ChassisConfig::default(), start);
    for (i, &target) in SQUARE.iter().enumerate() {
        let from = rig.ctl.pose();
        let theory = theoretical_time(from, target);
        let leg = rig.leg(
            Order::Goto {
                x_mm: target.0 as f32,
                y_mm: target.1 as f32,
            },
            target,
        );
        check_leg(&format!("goto-square leg {}", i + 1), &leg, target, theory);
    }
    let truth = rig.chassis.pose();
    println!(
        "goto-square: back at start, ground truth ({:.3}, {:.3}) mm, odometry ({:.3}, {:.3}) mm",
        truth.x_mm,
        truth.y_mm,
        rig.ctl.pose().x_mm,
        rig.ctl.pose().y_mm
    );
    let svg_text = write_svg(&rig, "goto-square", &SQUARE);
    assert_picture(&svg_text, &SQUARE);
}

#[test]
fn goto_uturn_rotates_in_place_first() {
    let start = Pose::new(1500.0, 1000.0, 0.0);
    let target = (1000.0, 1000.0);
    let mut rig = Rig::new(ChassisConfig::default(), start);
    let theory = theoretical_time(start, target);
    // While the angular error is above the threshold: turning, not advancing.
    let threshold = Config::DEFAULT.turn_in_place_threshold_rad;
    let mut turning_steps = 0;
    let mut heading_when_advancing = None;
    let leg = rig.leg_observed(
        Order::Goto {
            x_mm: 1000.0,
            y_mm: 1000.0,
        },
        target,
        |rig| {
            let t = *rig.ctl.telemetry();
            let p = rig.chassis.pose();
            if heading_when_advancing.is_some() {
                return;
            }
            if t.angle_error.abs() <= threshold {
                heading_when_advancing = Some(p.theta_rad);
                return;
            }
            assert!(t.turning_in_place && t.v_target == 0.0, "{t:?}");
            let moved = (p.x_mm - 1500.0).hypot(p.y_mm - 1000.0);
            assert!(moved < 0.5, "advanced {moved} mm while turning in place");
            turning_steps += 1;
        },
    );
    let heading = heading_when_advancing.expect("the angular error fell below the threshold");
    assert!(
        heading.abs() > 2.5,
        "turned {heading} rad in place before advancing"
    );
    let turning_ms = turning_steps as f64 * rig.period_us as f64 / 1000.0;
    assert!(turning_ms > 500.0, "{turning_ms} ms turning");
    println!("goto-uturn: turned in place for {turning_ms} ms, to {heading:.3} rad");
    check_leg("goto-uturn", &leg, target, theory);
    let svg_text = write_svg(&rig, "goto-uturn", &[target]);
    assert_picture(&svg_text, &[target]);
}

#[test]
fn goto_wall_reports_blocked_within_200_ms_of_contact() {
    let cfg = ChassisConfig::default();
    let start = Pose::new(2300.0, 1000.0, 0.0);
    let mut rig = Rig::new(cfg, start);
    // On the table, but the footprint meets the east wall 100 mm before it.
    rig.ctl
        .command(Order::Goto {
            x_mm: 2950.0,
            y_mm: 1000.0,
        })
        .unwrap();
    let blocked_at = loop {
        rig.tick();
        if let MotionState::Blocked(reason) = rig.ctl.state() {
            assert_eq!(reason, motion::BlockReason::Stalled);
            break rig.now_us - rig.period_us;
        }
        assert_ne!(rig.ctl.state(), MotionState::Arrived);
        assert!(
            rig.now_us < 5_000_000,
            "never blocked: {:?}",
            rig.ctl.telemetry()
        );
    };
    let contact = rig
        .chassis
        .wall_contact()
        .expect("the robot is against the wall");
    assert_eq!(contact.wall, emulators::chassis::Wall::East);
    let delay_ms = (blocked_at - contact.since_us) as f64 / 1000.0;
    println!(
        "goto-wall: contact at {} µs, blocked {delay_ms} ms later",
        contact.since_us
    );
    assert!(blocked_at >= contact.since_us, "blocked before the contact");
    assert!(delay_ms < 200.0, "blocked {delay_ms} ms after contact");
    // Blocked: the board stops driving.
    for _ in 0..200 {
        rig.tick();
        assert_eq!(rig.ctl.telemetry().drive, motion::Drive::default());
    }
    let (il, ir) = rig.chassis.currents();
    assert!(
        il.abs() < 0.01 && ir.abs() < 0.01,
        "motors still driven: {il} A, {ir} A"
    );
    assert!(rig.chassis.pose().x_mm <= 3000.0 - cfg.robot_radius_mm);
    let svg_text = write_svg(&rig, "goto-wall", &[(2950.0, 1000.0)]);
    assert_eq!(
        polyline(&svg_text, "ground truth")
            .last()
            .map(|p| p.0.round()),
        Some(2850.0)
    );
}

#[test]
fn with_encoder_slip_the_odometry_arrives_and_the_ground_truth_drifts() {
    // Slip on: the controller still closes on its odometry; the ground truth is reported
    // (and is farther off than with slip off).
    let cfg = ChassisConfig {
        encoder_slip: 0.01,
        encoder_noise_counts: 2,
        seed: 7,
        ..ChassisConfig::default()
    };
    let mut rig = Rig::new(cfg, Pose::new(1000.0, 700.0, 0.0));
    let mut worst = 0.0f64;
    for &target in &SQUARE {
        let leg = rig.leg(
            Order::Goto {
                x_mm: target.0 as f32,
                y_mm: target.1 as f32,
            },
            target,
        );
        let miss = (f64::from(leg.end.x_mm) - target.0).hypot(f64::from(leg.end.y_mm) - target.1);
        assert!(miss < 1.0, "odometry {miss} mm from {target:?}");
        worst = worst.max(leg.max_truth_vs_odo);
    }
    println!("goto-square with 1 % encoder slip and ±2 counts noise: ground truth vs odometry up to {worst:.2} mm");
    assert!(
        worst > 2.0,
        "slip should make the odometry drift: {worst} mm"
    );
}

#[test]
fn pushed_while_holding_is_blocked() {
    // Arrived and holding; an opponent pushes backward harder than the motors can resist
    // (200 N against ~130 N of stall force at full duty).
    let mut rig = Rig::new(ChassisConfig::default(), Pose::new(1000.0, 1000.0, 0.0));
    rig.leg(Order::Straight { distance_mm: 200.0 }, (1200.0, 1000.0));
    assert_eq!(rig.ctl.state(), MotionState::Arrived);
    let before = rig.chassis.pose();
    rig.chassis.set_push(-200.0);
    let pushed_at = rig.now_us;
    while !matches!(rig.ctl.state(), MotionState::Blocked(_)) {
        rig.tick();
        assert!(
            rig.now_us - pushed_at < 1_000_000,
            "not blocked after 1 s of pushing"
        );
    }
    assert_eq!(
        rig.ctl.state(),
        MotionState::Blocked(motion::BlockReason::Pushed)
    );
    let moved = before.x_mm - rig.chassis.pose().x_mm;
    let ms = (rig.now_us - pushed_at) / 1000;
    println!("pushed: blocked after {ms} ms, pushed back {moved:.1} mm");
    assert!(moved > 0.0, "the push moved the robot back");
}

#[test]
fn a_stuck_encoder_in_the_loop_stops_the_robot() {
    // The left encoder reads a frozen count: the controller must not drive forever.
    let mut rig = Rig::new(ChassisConfig::default(), Pose::new(500.0, 1000.0, 0.0));
    rig.ctl
        .command(Order::Goto {
            x_mm: 2500.0,
            y_mm: 1000.0,
        })
        .unwrap();
    let frozen = rig.chassis.encoder_counts().0;
    let t0 = rig.now_us;
    while !matches!(rig.ctl.state(), MotionState::Blocked(_)) {
        rig.chassis.step(rig.now_us);
        let (_, r) = rig.chassis.encoder_counts();
        let d = rig.ctl.step(frozen, r);
        rig.chassis.set_duty(d.left.into(), d.right.into());
        rig.now_us += rig.period_us;
        assert!(
            rig.now_us - t0 < 2_000_000,
            "still driving after 2 s on a stuck encoder"
        );
    }
    assert_eq!(
        rig.ctl.state(),
        MotionState::Blocked(motion::BlockReason::Stalled)
    );
    let blocked_ms = (rig.now_us - t0) / 1000;
    assert!(blocked_ms < 300, "blocked only after {blocked_ms} ms");
    // Motors off: the robot coasts to a stop and stays.
    for _ in 0..500 {
        rig.tick();
    }
    let (v, w) = rig.chassis.speed();
    assert!(
        v.abs() < 1.0 && w.abs() < 0.01,
        "still moving: {v} mm/s, {w} rad/s"
    );
    let p = rig.chassis.pose();
    println!(
        "stuck encoder: blocked after {blocked_ms} ms, robot stopped at ({:.0}, {:.0}) mm, heading {:.2} rad",
        p.x_mm,
        p.y_mm,
        p.theta_rad
    );
}
