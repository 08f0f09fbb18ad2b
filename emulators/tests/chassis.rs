//! The chassis model on its own: motors, battery limit, encoder wheels, walls, slip and noise.
use std::f64::consts::PI;

use emulators::chassis::{Chassis, ChassisConfig, GroundPose, Wall};
use proptest::prelude::*;

fn at(x: f64, y: f64, theta: f64) -> GroundPose {
    GroundPose {
        x_mm: x,
        y_mm: y,
        theta_rad: theta,
    }
}

/// Runs `chassis` with constant duties for `ms` milliseconds, stepping every millisecond.
fn drive(chassis: &mut Chassis, now_us: &mut u64, left: f64, right: f64, ms: u64) {
    chassis.set_duty(left, right);
    chassis.step(*now_us);
    for _ in 0..ms {
        *now_us += 1000;
        chassis.step(*now_us);
    }
}

fn counts_per_mm(cfg: &ChassisConfig) -> f64 {
    f64::from(cfg.encoder_counts_per_rev) / (PI * cfg.encoder_wheel_diameter_mm)
}

#[test]
fn full_duty_reaches_the_no_load_speed_straight() {
    let cfg = ChassisConfig::default();
    let mut c = Chassis::new(cfg, at(300.0, 1000.0, 0.0));
    let mut t = 0;
    drive(&mut c, &mut t, 1.0, 1.0, 1500);
    let (v, w) = c.speed();
    // No-load: V / (ke·G) · r = 12 / (0.02·20) · 0.036 = 1080 mm/s, less friction.
    let m = cfg.motor;
    let no_load =
        cfg.battery_v / (m.kt_nm_per_a * m.gear_ratio) * cfg.drive_wheel_diameter_mm / 2.0;
    assert!(v < no_load && v > 0.95 * no_load, "{v} mm/s vs {no_load}");
    assert!(w.abs() < 1e-9);
    let p = c.pose();
    assert!((p.y_mm - 1000.0).abs() < 1e-6 && p.theta_rad.abs() < 1e-9);
    assert!(p.x_mm > 300.0 + 1000.0, "moved {} mm", p.x_mm - 300.0);
    // Encoder wheels roll the ground distance.
    let (l, r) = c.encoder_counts();
    let expected = (p.x_mm - 300.0) * counts_per_mm(&cfg);
    assert!(
        (f64::from(l) - expected).abs() <= 1.0 && l == r,
        "{l} {r} vs {expected}"
    );
}

#[test]
fn the_battery_voltage_is_the_limit() {
    let cfg = ChassisConfig::default();
    let speed = |duty: f64, battery: f64| {
        let mut c = Chassis::new(cfg, at(300.0, 1000.0, 0.0));
        c.set_battery_voltage(battery);
        let mut t = 0;
        drive(&mut c, &mut t, duty, duty, 1000);
        c.speed().0
    };
    assert_eq!(speed(3.0, 12.0), speed(1.0, 12.0), "duty clamped to 1");
    let half = speed(1.0, 6.0);
    let full = speed(1.0, 12.0);
    assert!(half < 0.52 * full && half > 0.4 * full, "{half} vs {full}");
    // Back to rest with no voltage (friction stops it).
    let mut c = Chassis::new(cfg, at(300.0, 1000.0, 0.0));
    let mut t = 0;
    drive(&mut c, &mut t, 1.0, 1.0, 500);
    drive(&mut c, &mut t, 0.0, 0.0, 2000);
    assert!(c.speed().0.abs() < 1.0, "{:?}", c.speed());
}

#[test]
fn opposite_duties_turn_in_place() {
    let cfg = ChassisConfig::default();
    let mut c = Chassis::new(cfg, at(1500.0, 1000.0, 0.0));
    let mut t = 0;
    drive(&mut c, &mut t, -0.5, 0.5, 800);
    let p = c.pose();
    assert!((p.x_mm - 1500.0).abs() < 1e-6 && (p.y_mm - 1000.0).abs() < 1e-6);
    assert!(p.theta_rad > 1.0, "turned left: {}", p.theta_rad);
    let (l, r) = c.encoder_counts();
    // Each encoder wheel rolls θ·E/2.
    let expected = p.theta_rad * cfg.encoder_track_mm / 2.0 * counts_per_mm(&cfg);
    assert!((f64::from(r) - expected).abs() <= 1.0, "{r} vs {expected}");
    assert!((f64::from(l) + expected).abs() <= 1.0, "{l} vs {expected}");
}

#[test]
fn walls_stop_the_robot_and_the_motors_stall() {
    let cfg = ChassisConfig::default();
    let mut c = Chassis::new(cfg, at(2700.0, 1000.0, 0.0));
    let mut t = 0;
    drive(&mut c, &mut t, 0.6, 0.6, 1500);
    let p = c.pose();
    assert!(p.x_mm <= 3000.0 - cfg.robot_radius_mm, "{}", p.x_mm);
    assert!(p.x_mm > 3000.0 - cfg.robot_radius_mm - 1.0, "{}", p.x_mm);
    let contact = c.wall_contact().expect("pressed against the east wall");
    assert_eq!(contact.wall, Wall::East);
    assert!(contact.since_us > 0 && contact.since_us < t);
    assert!(c.speed().0.abs() < 1e-9);
    let (il, _) = c.currents();
    let stall = 0.6 * cfg.battery_v / cfg.motor.resistance_ohm;
    assert!(
        (il - stall).abs() < 0.05 * stall,
        "{il} A vs stall {stall} A"
    );
    // The encoders stop with the robot.
    let before = c.encoder_counts();
    drive(&mut c, &mut t, 0.6, 0.6, 200);
    assert_eq!(c.encoder_counts(), before);
    // Backing off leaves the wall.
    drive(&mut c, &mut t, -0.5, -0.5, 300);
    assert!(c.wall_contact().is_none());
    assert!(c.pose().x_mm < p.x_mm - 10.0);
    // The other three walls.
    for (theta, wall) in [
        (PI, Wall::West),
        (PI / 2.0, Wall::North),
        (-PI / 2.0, Wall::South),
    ] {
        let mut c = Chassis::new(cfg, at(1500.0, 1000.0, theta));
        let mut t = 0;
        drive(&mut c, &mut t, 1.0, 1.0, 3000);
        assert_eq!(c.wall_contact().map(|w| w.wall), Some(wall));
    }
}

#[test]
fn the_step_pattern_does_not_change_the_result() {
    // Times on sub-step boundaries: stepping every 1 ms or every 7 ms gives the same bits.
    let cfg = ChassisConfig::default();
    let mut a = Chassis::new(cfg, at(1000.0, 1000.0, 0.3));
    let mut b = a.clone();
    a.set_duty(0.4, 0.7);
    b.set_duty(0.4, 0.7);
    a.step(0);
    b.step(0);
    for ms in 1..=700u64 {
        a.step(ms * 1000);
        if ms % 7 == 0 {
            b.step(ms * 1000);
        }
    }
    assert_eq!(a.pose(), b.pose());
    assert_eq!(a.encoder_counts(), b.encoder_counts());
    // Time going backwards is "no time elapsed".
    let before = a.pose();
    a.step(100);
    assert_eq!(a.pose(), before);
}

#[test]
fn slip_and_noise_are_seeded_and_deterministic() {
    let noisy = ChassisConfig {
        encoder_slip: 0.02,
        encoder_noise_counts: 3,
        seed: 42,
        ..ChassisConfig::default()
    };
    let run = |cfg: ChassisConfig| {
        let mut c = Chassis::new(cfg, at(500.0, 1000.0, 0.0));
        let mut t = 0;
        let mut readings = Vec::new();
        c.set_duty(0.5, 0.5);
        c.step(t);
        for _ in 0..1000 {
            t += 1000;
            c.step(t);
            readings.push(c.encoder_counts());
        }
        (readings, c.pose())
    };
    let (a, pose_a) = run(noisy);
    let (b, pose_b) = run(noisy);
    assert_eq!(a, b, "same seed, same readings");
    assert_eq!(pose_a, pose_b);
    let (c, _) = run(ChassisConfig { seed: 43, ..noisy });
    assert_ne!(a, c, "another seed, other readings");
    let (clean, pose_clean) = run(ChassisConfig::default());
    assert_eq!(pose_a, pose_clean, "encoder slip does not move the robot");
    // Slip under-reads (on average 1 % of the travel here); noise alone does not accumulate.
    let last = |r: &[(i32, i32)]| f64::from(r[r.len() - 1].0);
    let ratio = last(&a) / last(&clean);
    assert!(ratio < 0.995 && ratio > 0.985, "{ratio}");
    let (only_noise, _) = run(ChassisConfig {
        encoder_slip: 0.0,
        ..noisy
    });
    let diffs: Vec<i32> = only_noise
        .iter()
        .zip(&clean)
        .map(|(n, c)| n.0 - c.0)
        .collect();
    assert!(diffs.iter().all(|d| d.abs() <= 3));
    assert!(diffs.iter().any(|&d| d != 0));
}

#[test]
fn quadrature_levels_are_a_gray_code() {
    let cfg = ChassisConfig::default();
    let mut c = Chassis::new(cfg, at(1000.0, 1000.0, 0.0));
    let mut t = 0;
    c.set_duty(0.02, 0.02);
    c.step(t);
    let mut last = (c.encoder_counts().0, c.quadrature(0));
    let mut transitions = 0;
    for _ in 0..20_000 {
        t += 50;
        c.step(t);
        let now = (c.encoder_counts().0, c.quadrature(0));
        if now.0 != last.0 {
            assert_eq!(now.0 - last.0, 1, "one count at a time at this speed");
            let changed = u8::from(now.1 .0 != last.1 .0) + u8::from(now.1 .1 != last.1 .1);
            assert_eq!(changed, 1, "{last:?} -> {now:?}");
            transitions += 1;
        }
        last = now;
    }
    assert!(transitions > 10, "{transitions}");
}

proptest! {
    #[test]
    fn the_robot_never_leaves_the_table(
        x in 200.0f64..2800.0, y in 200.0f64..1800.0, theta in -PI..PI,
        duties in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 1..12),
    ) {
        let cfg = ChassisConfig::default();
        let mut c = Chassis::new(cfg, at(x, y, theta));
        let mut t = 0;
        for (l, r) in duties {
            drive(&mut c, &mut t, l, r, 400);
            let p = c.pose();
            let rad = cfg.robot_radius_mm;
            prop_assert!(p.x_mm >= rad - 1e-6 && p.x_mm <= 3000.0 - rad + 1e-6, "{p:?}");
            prop_assert!(p.y_mm >= rad - 1e-6 && p.y_mm <= 2000.0 - rad + 1e-6, "{p:?}");
        }
    }
}
