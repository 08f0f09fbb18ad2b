//! Pacing the emulated world to the QEMU boards.
//!
//! Under `-icount` in real-time mode QEMU's guest time falls a few percent behind host time:
//! every time a guest wakes up, QEMU hands work between its threads, and guest time stands
//! still meanwhile (it counts instructions and idle host time only). Measured on 2 CPUs with the
//! seed scenario: -4 to -9 % depending on bus traffic and CPU pinning. A board that runs 5 %
//! slow stretches every duration it times by 5 %: a 1000 ms PWM ramp lasts 1050 ms of host
//! time, while an emulated AX-12 given a speed for 1000 ms arrives after 1000 ms of host time.
//!
//! So the world (bus hub, emulated IA, servo models) does not run on host time but on a
//! [`PacedClock`] that follows the boards: each log line carries the board's guest timestamp,
//! and the pacer compares it with the world's run time when the line arrived. A PI controller
//! sets the world's rate so that the mean error goes to zero; the boards then agree with the
//! world about time up to their differences with each other (reported as residual drift).
use std::time::Instant;

use bus_hub::PacedClock;

/// Proportional time constant: an error of 1 ms changes the rate by 1 ms / `TAU_P_US`.
const TAU_P_US: f64 = 100_000.0;
/// Integral time constant, seconds.
const TAU_I_S: f64 = 0.3;
/// The rate stays inside these bounds (a board slower than half speed is broken anyway).
const RATE_MIN: f64 = 0.5;
const RATE_MAX: f64 = 1.1;
/// How often the rate is recomputed, ns of host time.
const UPDATE_NS: u128 = 10_000_000;

#[derive(Debug, Clone, Copy, Default)]
struct Board {
    /// Guest µs minus world µs at the first observation.
    offset_us: Option<f64>,
    /// Guest time ahead of the world (µs) at the last observation.
    error_us: Option<f64>,
}

/// Follows the boards' guest clocks; see the module documentation.
#[derive(Debug)]
pub struct Pacer {
    clock: PacedClock,
    boards: Vec<Board>,
    integral: f64,
    last_update: Option<Instant>,
    /// The rates set so far, for the report (running figures: a run may last hours).
    rates: Option<PaceSummary>,
    updates: u64,
}

/// What the pacer did over a run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PaceSummary {
    /// Lowest rate (world ns per host ns).
    pub rate_min: f64,
    /// Mean rate.
    pub rate_mean: f64,
    /// Highest rate.
    pub rate_max: f64,
    /// Rate at the end of the run.
    pub rate_final: f64,
}

impl Pacer {
    /// A pacer driving `clock` from `boards` boards' observations.
    pub fn new(clock: PacedClock, boards: usize) -> Self {
        Pacer {
            clock,
            boards: vec![Board::default(); boards],
            integral: 1.0,
            last_update: None,
            rates: None,
            updates: 0,
        }
    }

    /// Board `board` logged a line stamped `guest_us` that reached the rig at `arrived`.
    pub fn observe(&mut self, board: usize, guest_us: u64, arrived: Instant) {
        let world_us = self.clock.run_ns_at(arrived) as f64 / 1000.0;
        let Some(b) = self.boards.get_mut(board) else {
            return;
        };
        let guest = guest_us as f64;
        let offset = *b.offset_us.get_or_insert(guest - world_us);
        b.error_us = Some(guest - offset - world_us);
    }

    /// Recomputes the world's rate (at most every 10 ms; call as often as convenient).
    pub fn update(&mut self, now: Instant) {
        let dt = match self.last_update {
            Some(last) if now.duration_since(last).as_nanos() < UPDATE_NS => return,
            Some(last) => now.duration_since(last).as_secs_f64(),
            None => 0.0,
        };
        self.last_update = Some(now);
        let errors: Vec<f64> = self.boards.iter().filter_map(|b| b.error_us).collect();
        if errors.is_empty() {
            return;
        }
        let error = errors.iter().sum::<f64>() / errors.len() as f64;
        let p = error / TAU_P_US;
        self.integral = (self.integral + p * dt / TAU_I_S).clamp(RATE_MIN, RATE_MAX);
        let rate = (self.integral + p).clamp(RATE_MIN, RATE_MAX);
        self.clock.set_rate_at(now, rate);
        self.updates += 1;
        let n = self.updates as f64;
        let r = self.rates.get_or_insert(PaceSummary {
            rate_min: rate,
            rate_mean: rate,
            rate_max: rate,
            rate_final: rate,
        });
        r.rate_min = r.rate_min.min(rate);
        r.rate_max = r.rate_max.max(rate);
        r.rate_mean += (rate - r.rate_mean) / n;
        r.rate_final = rate;
    }

    /// Each board's guest time ahead of the world at its last observation (µs).
    pub fn errors_us(&self) -> Vec<Option<f64>> {
        self.boards.iter().map(|b| b.error_us).collect()
    }

    /// Rates over the run (`None` before the first update).
    pub fn summary(&self) -> Option<PaceSummary> {
        self.rates
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    /// A board whose guest clock runs at `speed` of host time: the pacer brings the world to
    /// the same speed, and the error to (nearly) zero.
    #[test]
    fn converges_to_the_boards_speed() {
        let start = Instant::now();
        let clock = PacedClock::starting_at(start);
        let mut pacer = Pacer::new(clock.clone(), 1);
        let speed = 0.94;
        // Simulated host time: observations every 5 ms, stamped by the slow guest. The clock
        // is queried at future instants, so the test needs no sleeping.
        let mut rate_after_2s = 0.0;
        for k in 1..=800u64 {
            let at = start + Duration::from_millis(5 * k);
            let guest_us = (5_000.0 * k as f64 * speed) as u64;
            pacer.observe(0, guest_us, at);
            pacer.update(at);
            if k == 400 {
                rate_after_2s = clock.rate();
            }
        }
        assert!((rate_after_2s - speed).abs() < 0.01, "rate {rate_after_2s}");
        let summary = pacer.summary().unwrap();
        assert!(summary.rate_min <= summary.rate_mean && summary.rate_mean <= summary.rate_max);
        assert_eq!(summary.rate_final, clock.rate());
        assert!((summary.rate_final - speed).abs() < 0.01, "{summary:?}");
        let error = pacer.errors_us()[0].unwrap();
        assert!(error.abs() < 1_000.0, "error {error} µs after 4 s");
    }
}
