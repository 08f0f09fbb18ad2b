//! Hobby (PWM) servo model.
//!
//! # Modelling decisions
//!
//! - **Input**: the pulse width, in 0.1 µs units (the unit the multi-function board's
//!   destinations use). A pulse maps linearly to a target angle: 500 µs (5000) ↔ 0°,
//!   2500 µs (25000) ↔ 180° by default ([`PwmServoConfig`]); a non-zero pulse outside the range
//!   is **clamped** to it.
//! - **No signal** (pulse 0): the servo stops where it is and goes limp (no holding torque; no
//!   external force is modelled, so it stays put). [`PwmServo::has_signal`] is `false`,
//!   [`PwmServo::moving`] is `false`. The next non-zero pulse resumes from that position.
//! - **Slew**: the angle moves toward the target at a constant rate, no acceleration, and stops
//!   exactly on it; default 0.10 s per 60° (600 °/s, a typical analog servo at no load).
//!   `slew_us_per_60deg = 0` means instantaneous.
//! - **Position readback**: [`PwmServo::position_as_pulse_tenth_us`] is the pulse that
//!   commands the current angle (the inverse mapping, rounded to 0.1 µs); at rest on a target
//!   it is exactly the (clamped) commanded pulse.
//! - **Power-up**: at the centre (1500 µs, 90°), no signal.
//! - The integration is exact integer arithmetic: results do not depend on how often
//!   [`PwmServo::step`] is called.

/// Geometry and speed of a PWM servo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PwmServoConfig {
    /// Pulse of the 0° end, 0.1 µs units (default 5000 = 500 µs).
    pub min_pulse_tenth_us: u16,
    /// Pulse of the far end, 0.1 µs units (default 25000 = 2500 µs).
    pub max_pulse_tenth_us: u16,
    /// Angle covered between the two pulses, degrees (default 180).
    pub range_deg: u16,
    /// Time to turn 60°, µs (default 100 000 = 0.10 s); 0 = instantaneous.
    pub slew_us_per_60deg: u32,
}

impl Default for PwmServoConfig {
    fn default() -> Self {
        PwmServoConfig {
            min_pulse_tenth_us: 5_000,
            max_pulse_tenth_us: 25_000,
            range_deg: 180,
            slew_us_per_60deg: 100_000,
        }
    }
}

/// A hobby servo.
#[derive(Debug, Clone)]
pub struct PwmServo {
    cfg: PwmServoConfig,
    /// Position in internal steps: pulse (0.1 µs) × `fine_per_tenth`.
    pos_fine: u64,
    target_fine: u64,
    signal: bool,
    last_us: Option<u64>,
}

impl Default for PwmServo {
    fn default() -> Self {
        Self::new(PwmServoConfig::default())
    }
}

impl PwmServo {
    /// A servo at the centre of its range, no signal. A config with `max ≤ min` pulse is
    /// repaired to a 1-tick range above `min`.
    pub fn new(cfg: PwmServoConfig) -> Self {
        let mut cfg = cfg;
        if cfg.max_pulse_tenth_us <= cfg.min_pulse_tenth_us {
            cfg.max_pulse_tenth_us = cfg.min_pulse_tenth_us.saturating_add(1);
            cfg.min_pulse_tenth_us = cfg.max_pulse_tenth_us - 1;
        }
        let centre = (cfg.min_pulse_tenth_us as u64 + cfg.max_pulse_tenth_us as u64) / 2;
        let mut s = PwmServo {
            cfg,
            pos_fine: 0,
            target_fine: 0,
            signal: false,
            last_us: None,
        };
        s.pos_fine = centre * s.fine_per_tenth();
        s.target_fine = s.pos_fine;
        s
    }

    /// The configuration in use.
    pub fn config(&self) -> PwmServoConfig {
        self.cfg
    }

    /// Internal steps per 0.1 µs of pulse: `range_deg × slew_us` (at least 1), so that the
    /// slew rate is exactly `60 × (max − min)` steps per µs.
    fn fine_per_tenth(&self) -> u64 {
        (self.cfg.range_deg as u64 * self.cfg.slew_us_per_60deg as u64).max(1)
    }

    fn rate_per_us(&self) -> u64 {
        60 * (self.cfg.max_pulse_tenth_us - self.cfg.min_pulse_tenth_us) as u64
    }

    /// New pulse width (0.1 µs units; 0 = no signal) from `now_us`.
    pub fn set_pulse(&mut self, pulse_tenth_us: u16, now_us: u64) {
        self.step(now_us);
        if pulse_tenth_us == 0 {
            self.signal = false;
            self.target_fine = self.pos_fine;
            return;
        }
        self.signal = true;
        let p = pulse_tenth_us.clamp(self.cfg.min_pulse_tenth_us, self.cfg.max_pulse_tenth_us);
        self.target_fine = p as u64 * self.fine_per_tenth();
        if self.cfg.slew_us_per_60deg == 0 {
            self.pos_fine = self.target_fine;
        }
    }

    /// Advances the motion to `now_us`.
    pub fn step(&mut self, now_us: u64) {
        let dt = match self.last_us {
            Some(last) if now_us > last => now_us - last,
            _ => 0,
        };
        self.last_us = Some(self.last_us.map_or(now_us, |l| l.max(now_us)));
        if !self.signal {
            return;
        }
        let adv = (dt as u128 * self.rate_per_us() as u128).min(u64::MAX as u128) as u64;
        let adv = adv.min(self.pos_fine.abs_diff(self.target_fine));
        if self.target_fine > self.pos_fine {
            self.pos_fine += adv;
        } else {
            self.pos_fine -= adv;
        }
    }

    /// Current angle, degrees (0 at the minimum pulse).
    pub fn angle_deg(&self) -> f32 {
        let min = self.cfg.min_pulse_tenth_us as f64 * self.fine_per_tenth() as f64;
        let span = (self.cfg.max_pulse_tenth_us - self.cfg.min_pulse_tenth_us) as f64
            * self.fine_per_tenth() as f64;
        ((self.pos_fine as f64 - min) / span * self.cfg.range_deg as f64) as f32
    }

    /// The pulse width (0.1 µs units) that commands the current angle, rounded.
    pub fn position_as_pulse_tenth_us(&self) -> u16 {
        let f = self.fine_per_tenth();
        ((self.pos_fine + f / 2) / f) as u16
    }

    /// The (clamped) pulse the servo is heading to, 0.1 µs units; its own position when there
    /// is no signal.
    pub fn target_pulse_tenth_us(&self) -> u16 {
        let f = self.fine_per_tenth();
        ((self.target_fine + f / 2) / f) as u16
    }

    /// Whether a pulse is being received.
    pub fn has_signal(&self) -> bool {
        self.signal
    }

    /// Whether the servo is still turning toward its target.
    pub fn moving(&self) -> bool {
        self.signal && self.pos_fine != self.target_fine
    }
}
