//! The hub's time base: nanoseconds since the start of the run.
//!
//! Every time in this crate is a `u64` count of nanoseconds since the run started ("run time"),
//! named `*_ns`. Nanoseconds rather than microseconds so that character times at non-round baud
//! rates (86 805.5 ns at 115 200 baud, 8N1) do not accumulate rounding drift over a burst;
//! [`WireEvent::start_us`](crate::WireEvent::start_us) and friends convert for display.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// A source of run time.
pub trait Clock: Send {
    /// Nanoseconds since the start of the run.
    fn now_ns(&self) -> u64;

    /// Virtual clocks jump to `t_ns` (never backwards) and return `true`; real clocks cannot be
    /// moved and return `false`. The hub's run loop uses this to run in virtual time (no sleeping).
    fn advance_to(&self, _t_ns: u64) -> bool {
        false
    }

    /// Whether this clock is virtual (see [`Clock::advance_to`]).
    fn is_virtual(&self) -> bool {
        false
    }
}

/// The real clock: `CLOCK_MONOTONIC` (via [`Instant`]) since the clock was created.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    start: Instant,
}

impl MonotonicClock {
    /// A clock whose zero is now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
        }
    }

    /// A clock whose zero is `start` (to share one time base between components).
    pub fn starting_at(start: Instant) -> Self {
        Self { start }
    }

    /// The instant of run time zero.
    pub fn start(&self) -> Instant {
        self.start
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // u64 nanoseconds cover 584 years.
        self.start.elapsed().as_nanos() as u64
    }
}

/// A manual (virtual) clock for deterministic tests and the native virtual-time mode.
///
/// Clones share the same time, so a test keeps one clone and hands another to the hub.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now: Arc<AtomicU64>,
}

impl ManualClock {
    /// A manual clock at t = 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the time. Moving backwards is ignored (run time is monotonic).
    pub fn set_ns(&self, t_ns: u64) {
        self.now.fetch_max(t_ns, Ordering::SeqCst);
    }

    /// Advances the time by `dt_ns`.
    pub fn advance_ns(&self, dt_ns: u64) {
        self.now.fetch_add(dt_ns, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }

    fn advance_to(&self, t_ns: u64) -> bool {
        self.set_ns(t_ns);
        true
    }

    fn is_virtual(&self) -> bool {
        true
    }
}

/// A real clock whose rate can be adjusted while it runs: run time advances `rate` ns per
/// host ns, continuously (changing the rate never makes it jump). Cheap to clone; clones share
/// the clock.
///
/// The scenario runner uses it to pace the emulated world (hub, emulated boards, plant) to the
/// emulated firmware: QEMU's guest time can fall a few percent behind host time, and a world
/// that ran on host time would then disagree with the boards about every duration.
#[derive(Debug, Clone)]
pub struct PacedClock {
    start: Instant,
    state: Arc<std::sync::Mutex<Pace>>,
}

#[derive(Debug, Clone, Copy)]
struct Pace {
    /// Host ns since `start` at the last rate change.
    anchor_host_ns: u64,
    /// Run ns at the last rate change.
    anchor_run_ns: u64,
    rate: f64,
}

impl PacedClock {
    /// A clock at run time 0 at `start`, running at host speed until told otherwise.
    pub fn starting_at(start: Instant) -> Self {
        PacedClock {
            start,
            state: Arc::new(std::sync::Mutex::new(Pace {
                anchor_host_ns: 0,
                anchor_run_ns: 0,
                rate: 1.0,
            })),
        }
    }

    fn host_ns(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.start).as_nanos() as u64
    }

    fn pace(&self) -> Pace {
        *self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Run time (ns) at host instant `at` (at or after the last rate change).
    pub fn run_ns_at(&self, at: Instant) -> u64 {
        let p = self.pace();
        let host = self.host_ns(at).max(p.anchor_host_ns);
        p.anchor_run_ns + ((host - p.anchor_host_ns) as f64 * p.rate) as u64
    }

    /// The current rate (run ns per host ns).
    pub fn rate(&self) -> f64 {
        self.pace().rate
    }

    /// Changes the rate from now on; `rate` is clamped to `0.1..=10.0`.
    pub fn set_rate(&self, rate: f64) {
        self.set_rate_at(Instant::now(), rate)
    }

    /// Changes the rate from host instant `now` on (an instant before the last change counts
    /// as that change's).
    pub fn set_rate_at(&self, now: Instant, rate: f64) {
        let mut p = self.state.lock().unwrap_or_else(|e| e.into_inner());
        let host = self.host_ns(now).max(p.anchor_host_ns);
        let run = p.anchor_run_ns + ((host - p.anchor_host_ns) as f64 * p.rate) as u64;
        *p = Pace {
            anchor_host_ns: host,
            anchor_run_ns: run,
            rate: rate.clamp(0.1, 10.0),
        };
    }
}

impl Clock for PacedClock {
    fn now_ns(&self) -> u64 {
        self.run_ns_at(Instant::now())
    }
}

#[cfg(test)]
mod paced_tests {
    use super::*;

    #[test]
    fn rate_changes_are_continuous_and_monotonic() {
        let clock = PacedClock::starting_at(Instant::now());
        let mut last = clock.now_ns();
        for rate in [1.0, 0.5, 0.9, 2.0, 0.95] {
            clock.set_rate(rate);
            assert_eq!(clock.rate(), rate);
            for _ in 0..1000 {
                let t = clock.now_ns();
                assert!(t >= last, "went back from {last} to {t}");
                last = t;
            }
        }
    }

    #[test]
    fn run_time_advances_at_the_rate() {
        let start = Instant::now();
        let clock = PacedClock::starting_at(start);
        clock.set_rate(0.5);
        let anchor = clock.now_ns();
        let later = Instant::now() + std::time::Duration::from_millis(100);
        let t = clock.run_ns_at(later);
        // 100 ms of host time (plus what elapsed since the anchor) at half speed.
        let advanced = t - anchor;
        assert!((50_000_000..=51_000_000).contains(&advanced), "{advanced}");
    }
}
