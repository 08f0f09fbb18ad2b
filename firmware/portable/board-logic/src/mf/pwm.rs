//! PWM servo outputs: one linear pulse ramp per channel, updated once per servo frame.

use super::{MfBoard, ServoPwm};

/// One linear pulse ramp of a PWM output.
#[derive(Debug, Clone, Copy)]
pub(super) struct PwmChannel {
    pub(super) from: u16,
    pub(super) to: u16,
    pub(super) t0_us: u64,
    pub(super) t1_us: u64,
    /// The output has been moved at least once (it is off until then).
    pub(super) driven: bool,
    /// Last value given to `set_pulse` (0 = off / never set).
    pub(super) output: u16,
    /// When `set_pulse` was last called (µs).
    pub(super) output_at_us: u64,
}

impl PwmChannel {
    pub(super) const fn new(start: u16) -> Self {
        PwmChannel {
            from: start,
            to: start,
            t0_us: 0,
            t1_us: 0,
            driven: false,
            output: 0,
            output_at_us: 0,
        }
    }

    /// Interpolated pulse at `now_us`.
    pub(super) fn at(&self, now_us: u64) -> u16 {
        if now_us >= self.t1_us {
            return self.to;
        }
        if now_us <= self.t0_us {
            return self.from;
        }
        let span = (self.t1_us - self.t0_us) as i64;
        let done = (now_us - self.t0_us) as i64;
        let delta = self.to as i64 - self.from as i64;
        let p = self.from as i64 + delta * done / span;
        p.clamp(0, u16::MAX as i64) as u16
    }
}

impl MfBoard {
    /// Updates the PWM outputs for `now_us` (the first half of [`MfBoard::poll`]).
    pub(super) fn run_pwm(&mut self, now_us: u64, pwm: &mut impl ServoPwm) {
        let frame = u64::from(self.config.pwm_update_us);
        for (ch, c) in self.pwm.iter_mut().enumerate() {
            if !c.driven {
                continue;
            }
            let p = c.at(now_us);
            // Once per servo frame during a ramp; at once for its start and its end.
            let due = c.output_at_us < c.t0_us
                || now_us >= c.t1_us
                || now_us.saturating_sub(c.output_at_us) >= frame;
            if p != c.output && due {
                c.output = p;
                c.output_at_us = now_us;
                pwm.set_pulse(ch as u8, p);
            }
        }
    }
}
