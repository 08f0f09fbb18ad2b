//! Host tests of the control crate: odometry against the issue's formulas, the profile, the
//! PID's anti-windup, config validation, orders, blocked detection.
use std::f64::consts::PI;

use motion::loops::{approach_speed, slew, trapezoid_time, Pid};
use motion::{
    wrap_angle, BlockReason, Config, Controller, MotionState, Odometry, Order, OrderError, Pose,
    Problem,
};
use proptest::prelude::*;

const CPR: f64 = 14_400.0;
const D: f64 = 55.0;
const E: f64 = 290.0;

fn mm_per_count() -> f64 {
    PI * D / CPR
}

/// The issue's formulas, in f64, step by step.
fn reference_odometry(start: (f64, f64, f64), steps: &[(i32, i32)]) -> (f64, f64, f64) {
    let (mut x, mut y, mut th) = start;
    for &(tl, tr) in steps {
        let dl = f64::from(tl) * mm_per_count();
        let dr = f64::from(tr) * mm_per_count();
        let ds = (dr + dl) / 2.0;
        let dth = (dr - dl) / E;
        x += ds * (th + dth / 2.0).cos();
        y += ds * (th + dth / 2.0).sin();
        th += dth;
    }
    (x, y, th)
}

fn odometry() -> Odometry {
    Odometry::new(Config::DEFAULT.mm_per_count(), E as f32)
}

proptest! {
    #[test]
    fn odometry_follows_the_issue_formulas(
        start in (0.0f64..3000.0, 0.0f64..2000.0, -3.0f64..3.0),
        steps in proptest::collection::vec((-60i32..60, -60i32..60), 1..2000),
        origin in (any::<i32>(), any::<i32>()),
    ) {
        let mut odo = odometry();
        odo.set_pose(Pose::new(start.0 as f32, start.1 as f32, start.2 as f32));
        // Arbitrary counter origin, wrapping included.
        let (mut cl, mut cr) = origin;
        odo.update(cl, cr);
        for &(tl, tr) in &steps {
            cl = cl.wrapping_add(tl);
            cr = cr.wrapping_add(tr);
            odo.update(cl, cr);
        }
        let (x, y, th) = reference_odometry(
            (f64::from(start.0 as f32), f64::from(start.1 as f32), f64::from(start.2 as f32)),
            &steps,
        );
        let p = odo.pose();
        // f32 against f64 over up to 2000 steps: far below a count (0.012 mm).
        prop_assert!((f64::from(p.x_mm) - x).abs() < 0.01, "x {} vs {}", p.x_mm, x);
        prop_assert!((f64::from(p.y_mm) - y).abs() < 0.01, "y {} vs {}", p.y_mm, y);
        let dth = f64::from(wrap_angle(p.theta_rad)) - f64::from(wrap_angle(th as f32));
        prop_assert!(wrap_angle(dth as f32).abs() < 1e-4, "theta {} vs {}", p.theta_rad, th);
    }

    #[test]
    fn equal_counts_drive_straight(n in -200_000i32..200_000, theta in -3.1f32..3.1) {
        let mut odo = odometry();
        odo.set_pose(Pose::new(1000.0, 1000.0, theta));
        odo.update(0, 0);
        odo.update(n, n);
        let p = odo.pose();
        let d = f64::from(n) * mm_per_count();
        prop_assert_eq!(p.theta_rad, theta);
        prop_assert!((f64::from(p.x_mm) - (1000.0 + d * f64::from(theta).cos())).abs() < 0.01);
        prop_assert!((f64::from(p.y_mm) - (1000.0 + d * f64::from(theta).sin())).abs() < 0.01);
    }

    #[test]
    fn opposite_counts_turn_in_place(n in -100_000i32..100_000) {
        let mut odo = odometry();
        odo.set_pose(Pose::new(500.0, 500.0, 0.0));
        odo.update(0, 0);
        // In many small steps, as a real rotation is read.
        for k in 1..=100 {
            let c = (i64::from(n) * k / 100) as i32;
            odo.update(-c, c);
        }
        let p = odo.pose();
        let expected = 2.0 * f64::from(n) * mm_per_count() / E;
        prop_assert!((f64::from(p.x_mm) - 500.0).abs() < 1e-3);
        prop_assert!((f64::from(p.y_mm) - 500.0).abs() < 1e-3);
        prop_assert!((f64::from(odo.heading_unwrapped()) - expected).abs() < 1e-4);
    }

    #[test]
    fn wrap_angle_stays_in_range(a in -1000.0f32..1000.0) {
        let w = wrap_angle(a);
        prop_assert!(w > -std::f32::consts::PI - 1e-6 && w <= std::f32::consts::PI + 1e-6);
        // Same direction.
        prop_assert!(((f64::from(w) - f64::from(a)).rem_euclid(2.0 * PI)).min(
            2.0 * PI - (f64::from(w) - f64::from(a)).rem_euclid(2.0 * PI)) < 1e-3);
    }

    #[test]
    fn approach_speed_is_bounded_signed_and_monotonic(
        e in -5000.0f32..5000.0, de in 0.0f32..100.0,
        vmax in 10.0f32..2000.0, a in 10.0f32..5000.0, zone in 0.1f32..50.0,
    ) {
        let v = approach_speed(e, vmax, a, zone);
        prop_assert!(v.abs() <= vmax);
        prop_assert!(v == 0.0 || v.signum() == e.signum());
        let further = approach_speed(e.abs() + de, vmax, a, zone);
        prop_assert!(further >= v.abs() - 1e-3);
        // Never faster than what a deceleration `a` can stop before the target (outside the
        // linear zone, where the law is exactly that).
        if e.abs() >= zone {
            prop_assert!(v * v <= 2.0 * a * e.abs() * 1.0001);
        }
    }

    #[test]
    fn pid_output_is_bounded_and_integral_does_not_wind_up(
        refs in proptest::collection::vec(-2000.0f32..2000.0, 1..500),
        kp in 0.0f32..0.1, ki in 0.0f32..1.0, ff in -2.0f32..2.0,
    ) {
        let mut pid = Pid::new(kp, ki, 0.0, 1.0);
        for r in refs {
            let u = pid.update(r, 0.0, ff, 0.001);
            prop_assert!(u.abs() <= 1.0);
            prop_assert!(pid.integral().abs() <= 1.0);
        }
    }
}

#[test]
fn the_profile_is_a_trapezoid_on_an_ideal_plant() {
    // Outer loop + slew on a perfect velocity follower: time and peak speed are the
    // trapezoid's.
    let (vmax, a, zone, dt) = (500.0f32, 1000.0f32, 3.0f32, 0.001f32);
    for target in [1000.0f32, 200.0, 50.0] {
        let (mut x, mut v, mut t, mut peak) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        while (target - x).abs() > 0.5 || v.abs() > 1.0 {
            v = slew(v, approach_speed(target - x, vmax, a, zone), a * dt);
            x += v * dt;
            t += dt;
            peak = peak.max(v);
            assert!(t < 10.0, "never arrives at {target}");
        }
        let theory = trapezoid_time(target, vmax, a);
        assert!(peak <= vmax, "peak {peak}");
        assert!(
            (t - theory).abs() / theory < 0.05,
            "{target} mm: {t} s vs {theory} s"
        );
        assert!(x - target < 0.5, "overshoot {}", x - target);
    }
    assert_eq!(trapezoid_time(1000.0, 500.0, 1000.0), 2.5);
    assert_eq!(trapezoid_time(100.0, 500.0, 1000.0), 2.0 * (0.1f32).sqrt());
}

#[test]
fn anti_windup_recovers_at_once_after_saturation() {
    // Saturated for 5 s with a big error, then the error reverses: the output must leave the
    // positive limit within a few periods (a wound-up integrator would hold it for seconds).
    let mut pid = Pid::new(0.004, 0.08, 0.0, 1.0);
    for _ in 0..5000 {
        assert_eq!(pid.update(1500.0, 0.0, 0.5, 0.001), 1.0);
    }
    let mut steps = 0;
    while pid.update(0.0, 100.0, 0.0, 0.001) > 0.0 {
        steps += 1;
        assert!(
            steps < 20,
            "output stuck positive: integral {}",
            pid.integral()
        );
    }
}

/// Every field that must be > 0, by name, with a setter.
type Setter = fn(&mut Config, f32);
fn positive_fields() -> Vec<(&'static str, Setter)> {
    vec![
        ("period_s", |c, v| c.period_s = v),
        ("encoder_wheel_diameter_mm", |c, v| {
            c.encoder_wheel_diameter_mm = v
        }),
        ("encoder_track_mm", |c, v| c.encoder_track_mm = v),
        ("max_speed_mm_s", |c, v| c.max_speed_mm_s = v),
        ("max_accel_mm_s2", |c, v| c.max_accel_mm_s2 = v),
        ("max_rot_speed_rad_s", |c, v| c.max_rot_speed_rad_s = v),
        ("max_rot_accel_rad_s2", |c, v| c.max_rot_accel_rad_s2 = v),
        ("distance_linear_zone_mm", |c, v| {
            c.distance_linear_zone_mm = v
        }),
        ("angle_linear_zone_rad", |c, v| c.angle_linear_zone_rad = v),
        ("turn_in_place_threshold_rad", |c, v| {
            c.turn_in_place_threshold_rad = v
        }),
        ("heading_hold_radius_mm", |c, v| {
            c.heading_hold_radius_mm = v
        }),
        ("arrive_distance_mm", |c, v| c.arrive_distance_mm = v),
        ("arrive_angle_rad", |c, v| c.arrive_angle_rad = v),
        ("arrive_speed_mm_s", |c, v| c.arrive_speed_mm_s = v),
        ("duty_max", |c, v| c.duty_max = v),
        ("block_speed_error_mm_s", |c, v| {
            c.block_speed_error_mm_s = v
        }),
        ("block_time_s", |c, v| c.block_time_s = v),
        ("table_x_mm", |c, v| c.table_x_mm = v),
        ("table_y_mm", |c, v| c.table_y_mm = v),
    ]
}

#[test]
fn nonsense_config_is_refused_naming_the_field() {
    assert!(Config::DEFAULT.validate().is_ok());
    for (name, set) in positive_fields() {
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let mut c = Config::DEFAULT;
            set(&mut c, bad);
            let err = Controller::new(c).expect_err(name);
            assert_eq!(err.field, name, "{bad} in {name}");
            let msg = err.to_string();
            assert!(msg.contains(&format!("`{name}`")), "{msg}");
            let expected = if bad.is_finite() {
                Problem::NotPositive
            } else {
                Problem::NotFinite
            };
            assert_eq!(err.problem, expected, "{name} = {bad}");
        }
    }
    let gains: [(&str, Setter); 4] = [
        ("wheel_kff", |c, v| c.wheel_kff = v),
        ("wheel_kp", |c, v| c.wheel_kp = v),
        ("wheel_ki", |c, v| c.wheel_ki = v),
        ("wheel_kd", |c, v| c.wheel_kd = v),
    ];
    for (name, set) in gains {
        let mut c = Config::DEFAULT;
        set(&mut c, -0.001);
        let err = c.validate().unwrap_err();
        assert_eq!((err.field, err.problem), (name, Problem::Negative));
    }
    let mut c = Config::DEFAULT;
    c.counts_per_rev = 0;
    assert_eq!(c.validate().unwrap_err().field, "counts_per_rev");
    let mut c = Config::DEFAULT;
    c.duty_max = 1.5;
    assert_eq!(c.validate().unwrap_err().problem, Problem::AboveMax(1.0));
    let mut c = Config::DEFAULT;
    c.wheel_kp = 0.0;
    c.wheel_ki = 0.0;
    assert_eq!(c.validate().unwrap_err().problem, Problem::NoFeedback);
    let e: &dyn core::error::Error = &Config {
        period_s: 0.0,
        ..Config::DEFAULT
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("period_s"));
}

fn controller_at(x: f32, y: f32, theta: f32) -> Controller {
    let mut c = Controller::new(Config::DEFAULT).unwrap();
    c.set_pose(Pose::new(x, y, theta));
    c.step(0, 0);
    c
}

#[test]
fn targets_outside_the_table_are_refused() {
    let mut c = controller_at(500.0, 500.0, 0.0);
    for (x, y) in [
        (-1.0, 500.0),
        (3000.5, 500.0),
        (500.0, -0.1),
        (500.0, 2001.0),
    ] {
        assert_eq!(
            c.command(Order::Goto { x_mm: x, y_mm: y }),
            Err(OrderError::OutsideTable { x_mm: x, y_mm: y })
        );
        assert_eq!(
            c.state(),
            MotionState::Idle,
            "a refused order changes nothing"
        );
    }
    assert_eq!(
        c.command(Order::Goto {
            x_mm: f32::NAN,
            y_mm: 1.0
        }),
        Err(OrderError::NotFinite)
    );
    assert_eq!(
        c.command(Order::Rotate {
            theta_rad: f32::INFINITY
        }),
        Err(OrderError::NotFinite)
    );
    assert!(c
        .command(Order::Goto {
            x_mm: 3000.0,
            y_mm: 0.0
        })
        .is_ok());
    assert_eq!(c.state(), MotionState::Moving);
}

#[test]
fn above_the_threshold_it_turns_in_place_below_it_advances() {
    // Target behind: wheel set-points opposite, no forward speed.
    let mut c = controller_at(1500.0, 1000.0, 0.0);
    c.command(Order::Goto {
        x_mm: 1000.0,
        y_mm: 1000.0,
    })
    .unwrap();
    for _ in 0..50 {
        c.step(0, 0);
        let t = c.telemetry();
        assert!(t.turning_in_place);
        assert_eq!(t.v_target, 0.0);
        assert!(t.w_target.abs() > 0.0);
    }
    let t = *c.telemetry();
    assert!((t.left_ref + t.right_ref).abs() < 1e-3, "{t:?}");
    // Target slightly off the heading (below the threshold): forward speed, reduced by the
    // angular error, and a turn toward it.
    let mut c = controller_at(1000.0, 1000.0, 0.0);
    c.command(Order::Goto {
        x_mm: 2000.0,
        y_mm: 1100.0,
    })
    .unwrap();
    c.step(0, 0);
    let t = *c.telemetry();
    assert!(!t.turning_in_place);
    let err = (0.1f32).atan();
    let expected = 500.0 * (1.0 - err / Config::DEFAULT.turn_in_place_threshold_rad);
    assert!(
        (t.v_target - expected).abs() < 1.0,
        "{} vs {expected}",
        t.v_target
    );
    assert!(t.w_target > 0.0, "turns left toward the target");
}

#[test]
fn a_stuck_encoder_is_blocked_not_driven_forever() {
    let mut c = controller_at(500.0, 500.0, 0.0);
    c.command(Order::Straight {
        distance_mm: 1000.0,
    })
    .unwrap();
    let period = Config::DEFAULT.period_s;
    let mut steps = 0;
    while c.state() == MotionState::Moving {
        c.step(0, 0);
        steps += 1;
        assert!(
            steps < 2000,
            "still driving after 2 s with encoders that never move"
        );
    }
    assert_eq!(c.state(), MotionState::Blocked(BlockReason::Stalled));
    let t = steps as f32 * period;
    assert!(t < 0.5, "blocked after {t} s");
    assert!(
        t >= Config::DEFAULT.block_time_s,
        "blocked after {t} s, before block_time_s"
    );
    let d = c.step(0, 0);
    assert_eq!((d.left, d.right), (0.0, 0.0), "blocked: motors off");
    // A new order drives again.
    c.command(Order::Stop).unwrap();
    assert_eq!(c.state(), MotionState::Moving);
}

#[test]
fn being_pushed_is_blocked() {
    // Idle and holding zero speed; the encoders say the robot moves backward at 300 mm/s.
    let mut c = controller_at(1500.0, 1000.0, 0.0);
    c.command(Order::Stop).unwrap();
    let per_step = (300.0 * Config::DEFAULT.period_s / Config::DEFAULT.mm_per_count()) as i32;
    let mut n = 0;
    let mut steps = 0;
    while !matches!(c.state(), MotionState::Blocked(_)) {
        n -= per_step;
        c.step(n, n);
        steps += 1;
        assert!(steps < 1000);
    }
    assert_eq!(c.state(), MotionState::Blocked(BlockReason::Pushed));
}

#[test]
fn rotate_and_straight_orders_set_the_expected_set_points() {
    let mut c = controller_at(1000.0, 1000.0, 0.0);
    c.command(Order::Rotate { theta_rad: -1.0 }).unwrap();
    c.step(0, 0);
    let t = *c.telemetry();
    assert!(t.w_target < 0.0 && t.v_target == 0.0, "{t:?}");
    assert!((t.angle_error + 1.0).abs() < 1e-6);

    let mut c = controller_at(1000.0, 1000.0, 0.5);
    c.command(Order::Straight {
        distance_mm: -300.0,
    })
    .unwrap();
    c.step(0, 0);
    let t = *c.telemetry();
    assert!(t.v_target < 0.0, "backward: {t:?}");
    assert!(t.angle_error.abs() < 1e-5, "holds its heading: {t:?}");
    assert!((t.distance_error - 300.0).abs() < 1e-3, "{t:?}");
}

proptest! {
    #[test]
    fn sin_cos_is_f32_accurate(x in -1000.0f32..1000.0) {
        let (s, c) = motion::trig::sin_cos(x);
        let xd = f64::from(x);
        prop_assert!((f64::from(s) - xd.sin()).abs() < 2e-7, "sin {x}: {s} vs {}", xd.sin());
        prop_assert!((f64::from(c) - xd.cos()).abs() < 2e-7, "cos {x}: {c} vs {}", xd.cos());
    }
}

#[test]
fn sin_cos_of_special_values() {
    assert_eq!(motion::trig::sin_cos(0.0), (0.0, 1.0));
    let (s, c) = motion::trig::sin_cos(f32::NAN);
    assert!(s.is_nan() && c.is_nan());
    assert!(motion::trig::sin_cos(f32::INFINITY).0.is_nan());
}

#[test]
fn reconfigure_validates_and_keeps_the_geometry() {
    let mut c = Controller::new(Config::DEFAULT).unwrap();
    let bad = Config {
        max_speed_mm_s: -1.0,
        ..Config::DEFAULT
    };
    let err = c.reconfigure(bad).unwrap_err();
    assert_eq!(err.field, "max_speed_mm_s");
    assert_eq!(
        c.config(),
        &Config::DEFAULT,
        "a refused config changes nothing"
    );
    let new = Config {
        max_speed_mm_s: 300.0,
        period_s: 0.01,
        ..Config::DEFAULT
    };
    c.reconfigure(new).unwrap();
    assert_eq!(c.config().max_speed_mm_s, 300.0);
    assert_eq!(
        c.config().period_s,
        Config::DEFAULT.period_s,
        "geometry kept"
    );
}
