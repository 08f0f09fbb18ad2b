//! How a run is asked for ([`RunOptions`]) and how it reports its progress ([`RunProgress`]):
//! what every phase of the runner reads, defined apart from them so that none imports back up.
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// How to run.
#[derive(Clone)]
pub struct RunOptions {
    /// Where to write the trace, logs and report (created if missing).
    pub out_dir: PathBuf,
    /// Where board images named in the spec (`mf`, `ia`, `power`) are.
    pub firmware_dir: PathBuf,
    /// Print progress to stderr.
    pub progress: bool,
    /// Set (e.g. by a Ctrl-C handler) to end the run early: everything recorded so far is
    /// still written, and the report says the run was interrupted.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Called about every 100 ms of wall time while the scenario runs (for a progress bar).
    pub observer: Option<Observer>,
    /// A QEMU board that does not reach the barrier for this long (wall time) is reported
    /// stuck and stopped; the run goes on without it.
    pub stuck_after: Duration,
    /// Longest step between two barriers (ns of virtual time). The default, one character at
    /// the fastest line's baud rate, delivers every byte exactly; a longer one runs faster
    /// and delivers up to one quantum late (the report gives the worst error).
    pub quantum_ns: Option<u64>,
    /// Take longer steps where the protocol says nothing unknown can reach a board: while
    /// no question is out on the bus (only the IA speaks unasked), within an AX-12 bus's
    /// reply delay, on an I/O link after its straps, and while QEMU boards sleep in `wfi`
    /// (a sleeping board is left parked until its timer or a byte wakes it). Deliveries stay
    /// exact (the report's worst delivery error says so); off, every step is one quantum and
    /// every board crosses every barrier.
    pub protocol_lookahead: bool,
    /// Play these recorded frames instead of the emulated IA (`rig replay`): the spec's
    /// emulated IA node sends them at their times and the run ends after the last.
    pub replay: Option<Arc<crate::replay::Script>>,
    /// Write only `report.json` when the run passes; a failing run
    /// writes everything. Sweeps keep a passing run's report only, and a long run's trace
    /// (a 90 s match's is 180 MB) is then never written.
    pub only_report_when_passed: bool,
    /// How QEMU boards idle: in `wfi` (the default, as on the chips; the plugin keeps the
    /// clock across the sleep) or by polling (a board that never sleeps: every idle
    /// instruction is emulated).
    pub idle: Idle,
}

/// How QEMU boards idle (`rig run --idle`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Idle {
    /// In `wfi`, when the lockstep plugin can follow a sleep (else by polling, with a
    /// warning).
    #[default]
    Wfi,
    /// By polling, never sleeping.
    Poll,
}

impl RunOptions {
    /// Defaults: no progress, no interrupt flag, stuck after 10 s, exact quantum.
    pub fn new(out_dir: impl Into<PathBuf>, firmware_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            out_dir: out_dir.into(),
            firmware_dir: firmware_dir.into(),
            progress: false,
            interrupt: None,
            observer: None,
            stuck_after: Duration::from_secs(10),
            quantum_ns: None,
            protocol_lookahead: true,
            replay: None,
            only_report_when_passed: false,
            idle: Idle::Wfi,
        }
    }
}

/// A progress callback, see [`RunOptions::observer`].
pub type Observer = Arc<dyn Fn(&RunProgress) + Send + Sync>;

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("out_dir", &self.out_dir)
            .field("firmware_dir", &self.firmware_dir)
            .field("progress", &self.progress)
            .field("interrupt", &self.interrupt.is_some())
            .field("observer", &self.observer.is_some())
            .field("stuck_after", &self.stuck_after)
            .field("quantum_ns", &self.quantum_ns)
            .field("protocol_lookahead", &self.protocol_lookahead)
            .field("replay", &self.replay.as_ref().map(|s| s.frames.len()))
            .field("only_report_when_passed", &self.only_report_when_passed)
            .field("idle", &self.idle)
            .finish()
    }
}

/// Where a run is, for [`RunOptions::observer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunProgress {
    /// `false` while the emulated IA discovers the boards (before time zero; without an
    /// emulated IA time zero is the boot).
    pub started: bool,
    /// Scenario time elapsed (virtual, after time zero), ms.
    pub elapsed_ms: u64,
    /// The scenario's duration, ms.
    pub duration_ms: u64,
    /// Virtual time per wall time so far.
    pub real_time_factor: f64,
}
