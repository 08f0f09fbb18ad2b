//! AX-12 unit conversions.
//!
//! Position: 0..=1023 over 300° (≈ 0.293° per unit, 512 = centre). Moving speed: ≈ 0.111 rpm
//! per unit, 1..=1023 (1023 ≈ 114 rpm); **0 means "maximum speed, no speed control"**, so the
//! speed helpers never return 0.

/// Highest position value.
pub const POSITION_MAX: u16 = 1023;
/// Angle covered by positions 0..=1023, in degrees.
pub const POSITION_RANGE_DEG: f32 = 300.0;
/// rpm per moving-speed unit.
pub const RPM_PER_SPEED_UNIT: f32 = 0.111;
/// Highest moving-speed value.
pub const SPEED_MAX: u16 = 1023;

fn round_clamp(x: f32, lo: u16, hi: u16) -> u16 {
    // `f32::round` is not in `core`; NaN and negatives clamp to `lo`.
    if x.is_nan() || x <= lo as f32 {
        return lo;
    }
    if x >= hi as f32 {
        return hi;
    }
    (x + 0.5) as u16
}

/// Position units to degrees (0..=300).
pub fn position_to_degrees(position: u16) -> f32 {
    position.min(POSITION_MAX) as f32 * POSITION_RANGE_DEG / POSITION_MAX as f32
}

/// Degrees to the nearest position unit, clamped to 0..=1023.
pub fn degrees_to_position(degrees: f32) -> u16 {
    round_clamp(
        degrees * POSITION_MAX as f32 / POSITION_RANGE_DEG,
        0,
        POSITION_MAX,
    )
}

/// Moving-speed units (1..=1023) to rpm; 0 ("no control") maps to the maximum, ≈ 113.6 rpm.
pub fn speed_to_rpm(speed: u16) -> f32 {
    let s = match speed & 0x3FF {
        0 => SPEED_MAX,
        s => s,
    };
    s as f32 * RPM_PER_SPEED_UNIT
}

/// rpm to the nearest moving-speed unit, clamped to 1..=1023 (never 0).
pub fn rpm_to_speed(rpm: f32) -> u16 {
    round_clamp(rpm / RPM_PER_SPEED_UNIT, 1, SPEED_MAX)
}

/// Present Speed / Present Load register (bit 10 = direction, CW) to a signed value:
/// positive CCW, negative CW (units of the register, 0..=1023).
pub fn signed_present(raw: u16) -> i16 {
    let mag = (raw & 0x3FF) as i16;
    if raw & 0x400 != 0 {
        -mag
    } else {
        mag
    }
}

/// The seed's `AX12_Calculate_speed`: the moving speed that takes the servo from `present` to
/// `goal` (position units) in `time_ms`.
///
/// speed = distance × (300/1023 °/unit) / (time_ms / 1000 s) / (6 °/s per rpm) /
/// (0.111 rpm per unit) = distance × 3·10⁸ / (681 318 × time_ms), **rounded up** so the servo
/// arrives no later than asked (it then waits at the goal), and clamped to 1..=1023: never 0,
/// which would mean "maximum speed, no control". A zero `time_ms` (as fast as possible) gives
/// 1023; a zero distance gives 1. Positions are clamped to 0..=1023 first.
pub fn moving_speed_for(present: u16, goal: u16, time_ms: u16) -> u16 {
    let d = present.min(POSITION_MAX).abs_diff(goal.min(POSITION_MAX)) as u64;
    if time_ms == 0 {
        return SPEED_MAX;
    }
    let num = d * 300_000_000;
    let den = 681_318 * time_ms as u64;
    let speed = num.div_ceil(den);
    speed.clamp(1, SPEED_MAX as u64) as u16
}

/// Time in ms a move of `present → goal` takes at moving speed `speed` (0 = maximum speed).
pub fn move_time_ms(present: u16, goal: u16, speed: u16) -> u32 {
    let s = match speed & 0x3FF {
        0 => SPEED_MAX,
        s => s,
    } as u64;
    let d = present.min(POSITION_MAX).abs_diff(goal.min(POSITION_MAX)) as u64;
    (d * 300_000_000).div_ceil(681_318 * s) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions() {
        assert_eq!(position_to_degrees(0), 0.0);
        assert_eq!(position_to_degrees(1023), 300.0);
        assert_eq!(degrees_to_position(150.0), 512);
        assert_eq!(degrees_to_position(-5.0), 0);
        assert_eq!(degrees_to_position(400.0), 1023);
        assert_eq!(degrees_to_position(f32::NAN), 0);
        for p in 0..=1023 {
            assert_eq!(degrees_to_position(position_to_degrees(p)), p);
        }
    }

    #[test]
    fn speeds() {
        assert!((speed_to_rpm(1023) - 113.553).abs() < 0.01);
        assert_eq!(speed_to_rpm(0), speed_to_rpm(1023));
        assert_eq!(rpm_to_speed(0.0), 1);
        assert_eq!(rpm_to_speed(1000.0), 1023);
        assert_eq!(rpm_to_speed(11.1), 100);
        assert_eq!(signed_present(0x400 | 100), -100);
        assert_eq!(signed_present(100), 100);
    }

    #[test]
    fn calculate_speed() {
        // Seed: servo 17 to 512 in 1000 ms from 0: 512 units ≈ 150.1° in 1 s ≈ 25.02 rpm.
        assert_eq!(moving_speed_for(0, 512, 1000), 226);
        assert_eq!(moving_speed_for(512, 0, 1000), 226);
        assert_eq!(moving_speed_for(300, 300, 1000), 1);
        assert_eq!(moving_speed_for(0, 1023, 0), 1023);
        assert_eq!(moving_speed_for(0, 1023, 1), 1023);
        assert_eq!(moving_speed_for(0, 1023, u16::MAX), 7);
        for t in [1u16, 10, 100, 500, 1000, 5000, u16::MAX] {
            for (a, b) in [(0u16, 1023u16), (100, 900), (512, 513), (5000, 0)] {
                let s = moving_speed_for(a, b, t);
                assert!((1..=1023).contains(&s));
                // Rounded up: arrives no later than asked unless the speed saturated.
                if s < 1023 {
                    assert!(move_time_ms(a, b, s) <= t as u32, "{a}->{b} in {t}: {s}");
                }
            }
        }
    }
}
