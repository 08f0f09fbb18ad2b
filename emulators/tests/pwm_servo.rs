//! PWM hobby servo model.

use emulators::pwm_servo::{PwmServo, PwmServoConfig};
use proptest::prelude::*;

fn run(s: &mut PwmServo, t0: u64, dt: u64) -> u64 {
    let mut t = t0;
    while s.moving() {
        t += dt;
        s.step(t);
        assert!(t - t0 < 10_000_000);
    }
    t
}

#[test]
fn mapping_and_clamping() {
    for (pulse, deg) in [
        (5_000u16, 0.0f32),
        (15_000, 90.0),
        (25_000, 180.0),
        (10_000, 45.0),
        (1_000, 0.0),
        (30_000, 180.0),
    ] {
        let mut s = PwmServo::default();
        s.set_pulse(pulse, 0);
        s.step(1_000_000);
        assert!(
            (s.angle_deg() - deg).abs() < 1e-3,
            "{pulse}: {}",
            s.angle_deg()
        );
        assert!(!s.moving());
        assert_eq!(
            s.position_as_pulse_tenth_us(),
            pulse.clamp(5_000, 25_000),
            "readback in command units"
        );
    }
}

#[test]
fn power_up_centre_no_signal() {
    let s = PwmServo::default();
    assert_eq!(s.position_as_pulse_tenth_us(), 15_000);
    assert!((s.angle_deg() - 90.0).abs() < 1e-4);
    assert!(!s.has_signal() && !s.moving());
}

#[test]
fn default_slew_is_600_deg_per_s() {
    let mut s = PwmServo::default();
    s.set_pulse(5_000, 0);
    // 90° → 0°: 150 ms.
    let t = run(&mut s, 0, 1_000);
    assert_eq!(t, 150_000);
    s.set_pulse(25_000, 1_000_000);
    s.step(1_100_000);
    assert!((s.angle_deg() - 60.0).abs() < 1e-3, "{}", s.angle_deg());
    assert!(s.moving());
    assert_eq!(run(&mut s, 1_100_000, 1_000), 1_300_000, "180° in 300 ms");
    assert_eq!(s.position_as_pulse_tenth_us(), 25_000);
}

#[test]
fn configurable_slew() {
    let mut s = PwmServo::new(PwmServoConfig {
        slew_us_per_60deg: 200_000,
        ..PwmServoConfig::default()
    });
    s.set_pulse(25_000, 0);
    assert_eq!(run(&mut s, 0, 1_000), 300_000, "90° at 300 °/s");
    let mut s = PwmServo::new(PwmServoConfig {
        slew_us_per_60deg: 0,
        ..PwmServoConfig::default()
    });
    s.set_pulse(7_000, 0);
    assert!(!s.moving());
    assert_eq!(s.position_as_pulse_tenth_us(), 7_000);
}

#[test]
fn no_signal_stops_limp() {
    let mut s = PwmServo::default();
    s.set_pulse(25_000, 0);
    s.step(50_000);
    let held = s.position_as_pulse_tenth_us();
    assert!(held > 15_000 && held < 25_000);
    s.set_pulse(0, 50_000);
    s.step(1_000_000);
    assert!(!s.has_signal() && !s.moving());
    assert_eq!(s.position_as_pulse_tenth_us(), held);
    assert_eq!(s.target_pulse_tenth_us(), held);
    s.set_pulse(5_000, 1_000_000);
    assert!(s.moving());
}

#[test]
fn retarget_mid_move() {
    let mut s = PwmServo::default();
    s.set_pulse(25_000, 0);
    s.step(75_000); // 45° done: at 135°
    assert!((s.angle_deg() - 135.0).abs() < 1e-3);
    s.set_pulse(15_000, 75_000);
    assert_eq!(run(&mut s, 75_000, 500), 150_000);
    assert_eq!(s.position_as_pulse_tenth_us(), 15_000);
}

proptest! {
    #[test]
    fn arrival_time_and_readback(p in 1u16..=u16::MAX, dt in 1u64..=10_000) {
        let mut s = PwmServo::default();
        s.set_pulse(p, 0);
        let target = p.clamp(5_000, 25_000);
        let t = run(&mut s, 0, dt);
        // |Δ| tenth-µs × 180/20000 °/tenth / 600 °/s.
        let exact_us = (target as i64 - 15_000).unsigned_abs() as f64 * 180.0 / 20_000.0 / 600.0 * 1e6;
        prop_assert!((t as f64) >= exact_us - 1.0 && (t as f64) < exact_us + dt as f64 + 1.0,
            "{} µs for {}", t, exact_us);
        prop_assert_eq!(s.position_as_pulse_tenth_us(), target);
    }
}
