//! When a scenario is over, and how far it got, whichever loop (lockstep or host) runs it.
use std::sync::Arc;

use super::options::{RunOptions, RunProgress};
use super::setup;
use crate::spec::Scenario;

/// How long the run goes on after the IA's last exchange (or the scenario's end), ns.
const GRACE_NS: u64 = 10_000_000;

/// When a scenario is over, and how far it got, whichever loop runs it.
pub(super) struct Ending {
    record: Arc<std::sync::Mutex<crate::ia::IaRecord>>,
    has_ia: bool,
    duration_ns: u64,
    duration_ms: u64,
    finished_at: Option<u64>,
}

impl Ending {
    pub(super) fn new(scenario: &Scenario, setup: &setup::Setup) -> Self {
        Ending {
            record: setup.record.clone(),
            has_ia: setup.has_ia,
            duration_ns: scenario.duration_ms * 1_000_000,
            duration_ms: scenario.duration_ms,
            finished_at: None,
        }
    }

    /// The emulated IA's end of discovery, once it is over (none without an emulated IA).
    pub(super) fn ia_t0(&self) -> Option<u64> {
        setup::ia_state(&self.record).0
    }

    /// Time zero: the emulated IA's end of discovery, else the boot.
    fn t0(&self) -> Option<u64> {
        if self.has_ia {
            setup::ia_state(&self.record).0
        } else {
            Some(0)
        }
    }

    /// Whether the run is over at `now`: the duration after time zero, and the emulated IA's
    /// last exchange, then [`GRACE_NS`].
    pub(super) fn done(&mut self, now: u64) -> bool {
        let (t0, finished) = setup::ia_state(&self.record);
        if !self.has_ia {
            return now >= self.duration_ns;
        }
        if finished && self.finished_at.is_none() {
            self.finished_at = Some(now);
        }
        let end_ns = t0.map_or(u64::MAX, |t0| t0 + self.duration_ns);
        self.finished_at
            .is_some_and(|f| now >= f.max(end_ns) + GRACE_NS)
    }

    pub(super) fn progress(&self, opts: &RunOptions, started: std::time::Instant, t_ns: u64) {
        let Some(observe) = &opts.observer else {
            return;
        };
        let t0 = self.t0();
        let wall = started.elapsed().as_secs_f64();
        observe(&RunProgress {
            started: t0.is_some(),
            elapsed_ms: t0.map_or(0, |t0| t_ns.saturating_sub(t0) / 1_000_000),
            duration_ms: self.duration_ms,
            real_time_factor: if wall > 0.0 {
                t_ns as f64 / 1e9 / wall
            } else {
                0.0
            },
        });
    }
}
