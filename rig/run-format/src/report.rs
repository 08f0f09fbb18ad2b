//! `report.json`: what a run measured and judged.
use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::stats::Latency;
use crate::Clock;

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Report {
    /// The format of the run directory ([`crate::FORMAT_VERSION`] when written).
    pub format_version: u32,
    /// Scenario name.
    pub scenario: String,
    /// Every assertion held and the run was not interrupted.
    pub passed: bool,
    /// The run was stopped early (Ctrl-C): the figures cover only what ran.
    #[serde(default)]
    pub interrupted: bool,
    /// Each checked expectation.
    #[serde(default)]
    pub assertions: Vec<Assertion>,
    /// Answer latency per answering node, measured by the rig on the wire (on the run's clock).
    #[serde(default)]
    pub latency: BTreeMap<String, Latency>,
    /// Per node: the latency the board measured itself (guest clock), a cross-check.
    #[serde(default)]
    pub firmware_latency: BTreeMap<String, Latency>,
    /// Bus health.
    #[serde(default)]
    pub bus: BusHealth,
    /// Servo arrivals, one entry per checked move order.
    #[serde(default)]
    pub arrivals: Vec<OrderArrivals>,
    /// The run's clock: which, its resolution, quantum, delivery error, real-time factor.
    pub clock: ClockFigures,
    /// The lines of the run and their baud rates (the bus, each AX-12 bus, each I/O link).
    #[serde(default)]
    pub lines: Vec<Line>,
    /// Boards that left the run early (died, stuck, disconnected), by name.
    #[serde(default)]
    pub faults: BTreeMap<String, Fate>,
    /// What in the spec cannot hold as written, found before the run (`file:line:column: ...`),
    /// and what the run's files cannot show (a recording's host-clock stamps).
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Motion scenarios: each leg, the wall contact and the blocked report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::motion::Motion>,
    /// Match scenarios: the referee's verdict and the IA's own account.
    #[serde(default, rename = "match", skip_serializing_if = "Option::is_none")]
    pub r#match: Option<crate::game::Match>,
}

impl Report {
    /// An empty report of `scenario` on `clock`: passed, nothing judged yet.
    pub fn new(scenario: impl Into<String>, clock: Clock) -> Report {
        Report {
            format_version: crate::FORMAT_VERSION,
            scenario: scenario.into(),
            passed: true,
            interrupted: false,
            assertions: Vec::new(),
            latency: BTreeMap::new(),
            firmware_latency: BTreeMap::new(),
            bus: BusHealth::default(),
            arrivals: Vec::new(),
            clock: ClockFigures::on(clock),
            lines: Vec::new(),
            faults: BTreeMap::new(),
            warnings: Vec::new(),
            motion: None,
            r#match: None,
        }
    }

    /// The baud rate of `wire` (`lines`, else [`DEFAULT_BAUD`]).
    pub fn baud(&self, wire: &str) -> u32 {
        self.lines
            .iter()
            .find(|l| l.name == wire)
            .map_or(DEFAULT_BAUD, |l| l.baud)
    }

    /// Adds `a`, and fails the report if it failed.
    pub fn push(&mut self, a: Assertion) {
        self.passed &= a.passed;
        self.assertions.push(a);
    }
}

/// Baud rate of a wire that `lines` does not list.
pub const DEFAULT_BAUD: u32 = 1_000_000;

/// One checked expectation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Assertion {
    /// What was checked.
    pub name: String,
    /// Whether it held.
    pub passed: bool,
    /// What was measured, in `unit` (`null`: nothing, e.g. a servo that never arrived).
    #[serde(default)]
    pub measured: serde_json::Value,
    /// The limit it was held against (a number, or `[low, high]`), in `unit`.
    #[serde(default)]
    pub limit: serde_json::Value,
    /// The unit of `measured` and `limit`: [`NS`] for every time (whole ns of `clock`), else
    /// the quantity's own (`mm`, `mV`, `%`, servo steps; empty for counts).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub unit: String,
    /// The clock a time assertion was measured on (`unit` = [`NS`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock: Option<Clock>,
}

/// The unit of every time-valued assertion: whole nanoseconds of its `clock`. Reports show
/// them in µs or ms ([`Assertion::time_scale`]), at the edge.
pub const NS: &str = "ns";

impl Assertion {
    /// A time assertion: `measured_ns` (none: nothing measured) against `limit_ns` (a bound,
    /// or `[low, high]`: give two), in whole ns of `clock`.
    pub fn time(
        name: String,
        passed: bool,
        measured_ns: Option<u64>,
        limit_ns: &[u64],
        clock: Clock,
    ) -> Assertion {
        let limit = match limit_ns {
            [one] => (*one).into(),
            many => serde_json::json!(many),
        };
        Assertion {
            name,
            passed,
            measured: measured_ns.map_or(serde_json::Value::Null, Into::into),
            limit,
            unit: NS.into(),
            clock: Some(clock),
        }
    }

    /// For a time assertion, the unit people read it in and ns per that unit: µs when its
    /// limit is under 10 ms, else ms. `None` for other quantities.
    pub fn time_scale(&self) -> Option<(&'static str, f64)> {
        if self.unit != NS {
            return None;
        }
        let largest = match &self.limit {
            serde_json::Value::Array(a) => a.iter().filter_map(|v| v.as_f64()).fold(0.0, f64::max),
            v => v.as_f64().unwrap_or(0.0),
        };
        Some(if largest < 10_000_000.0 {
            ("µs", 1e3)
        } else {
            ("ms", 1e6)
        })
    }
}

/// ns of a duration given in ms by a person (a spec's limit), rounded to the ns.
pub fn ms_to_ns(ms: f64) -> u64 {
    (ms * 1e6).round().max(0.0) as u64
}

/// ns of a duration given in µs by a person (a spec's limit), rounded to the ns.
pub fn us_to_ns(us: f64) -> u64 {
    (us * 1e3).round().max(0.0) as u64
}

/// Bus health figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct BusHealth {
    /// Frames decoded.
    pub frames: usize,
    /// Decode errors (garbage, bad CRC, truncated, ...).
    pub decode_errors: usize,
    /// Collisions counted by the hub.
    pub collisions: u64,
    /// Polls without an answer in time (after discovery).
    pub timeouts: usize,
    /// Timeouts per polled address (only addresses that had some).
    pub timeouts_by_address: BTreeMap<u8, usize>,
    /// Polls sent (after discovery).
    pub polls: usize,
    /// Boards that never answered the bus master.
    pub absent: Vec<u8>,
    /// How long discovery took, ns of run time: the scenario's time zero.
    pub discovery_ns: Option<u64>,
}

/// The arrivals of one checked move order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct OrderArrivals {
    /// The order, numbered as in the spec (0 = its first `[[stimulus]]`).
    pub stimulus: usize,
    /// Each servo of the order the rig judged.
    pub servos: Vec<Arrival>,
}

/// Arrival of one servo of a move order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Arrival {
    /// Global servo ID.
    pub id: u8,
    /// Destination.
    pub destination: u16,
    /// ns after the order went on the wire, if it arrived.
    pub after_ns: Option<u64>,
}

/// One line of the run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Line {
    /// `bus`, `ax12:<board>`, `link:<board>`.
    pub name: String,
    /// Baud rate (8N1).
    pub baud: u32,
    /// Characters that crossed it.
    #[serde(default)]
    pub chars: usize,
}

/// How a board's run ended, when it did not end with the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Fate {
    /// QEMU exited (killed, crashed, or the firmware exited).
    Died {
        /// Run time of its last barrier, ns.
        at_ns: u64,
        /// Its exit status.
        status: String,
    },
    /// Its port went away (a bench board unplugged, its adapter gone).
    Disconnected {
        /// Run time the hub noticed, ns.
        at_ns: u64,
        /// The line (`bus`, `ax12:<board>`).
        line: String,
        /// What the port said.
        reason: String,
    },
    /// It stopped reaching the barrier (hung guest or host stall).
    Stuck {
        /// Run time of its last barrier, ns.
        at_ns: u64,
        /// Wall time waited, ns.
        waited_ns: u64,
    },
}

impl Fate {
    /// Run time it left, ns.
    pub fn at_ns(&self) -> u64 {
        match self {
            Fate::Died { at_ns, .. }
            | Fate::Disconnected { at_ns, .. }
            | Fate::Stuck { at_ns, .. } => *at_ns,
        }
    }
}

/// The run's clock and what keeping it cost.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct ClockFigures {
    /// The run's clock: `virtual` (lockstep) or `host` (bench, recordings).
    pub clock: Option<Clock>,
    /// Guest time per instruction: the resolution of every byte's timestamp, ns (lockstep).
    pub resolution_ns: Option<u64>,
    /// The exact step between two barriers (one character of the fastest line), ns (lockstep).
    pub quantum_ns: Option<u64>,
    /// The longest step taken, ns (longer than the quantum where the lookahead allowed).
    pub longest_step_ns: u64,
    /// Barriers crossed.
    pub barriers: u64,
    /// Times a board asleep was left parked through a barrier (its timer did not wake it by
    /// then and nothing reached it).
    pub skipped: u64,
    /// Times a board left asleep had to sleep up to the others first, bytes being due to it.
    pub catch_ups: u64,
    /// Bytes injected into QEMU UARTs.
    pub injected_bytes: u64,
    /// Worst lateness of an injected byte: the board's time when it got the byte minus the
    /// byte's wire end time, ns (lockstep).
    pub delivery_error_max_ns: Option<u64>,
    /// Run time covered on the run's clock, ns.
    pub run_ns: u64,
    /// Wall time taken, ns.
    pub wall_ns: u64,
    /// Run time over wall time.
    pub real_time_factor: f64,
    /// Barrier waits in which a board had to yield the CPU.
    pub yields: u64,
    /// Barrier waits in which a board slept (futex) while others ran a long step.
    pub sleeps: u64,
    /// `wfi` instructions executed by the boards.
    pub wfi: u64,
    /// Sleeps the boards took in `wfi` (QEMU halted the vCPU).
    pub naps: u64,
    /// Guest time the boards spent asleep, summed over the boards, ns.
    pub slept_ns: u64,
    /// Timing faults a board's plugin saw (never expected): QEMU's clock and its own apart
    /// after a sleep, or a UART without room for the bytes due to it.
    pub clock_slips: u64,
    /// Times QEMU had not read the bytes injected into a parked board within 200 ms of wall
    /// time: they reached the UART later, when QEMU read them (a timing fault; a host too
    /// loaded).
    pub unread_injections: u64,
    /// Host CPU time used by the rig and its QEMU boards over the run, ns.
    pub host_cpu_ns: u64,
    /// Host CPU-seconds per second of run time (the rig and its boards).
    pub host_cpu_per_run_s: f64,
    /// Host CPU time of each QEMU board over the run, ns.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub board_cpu_ns: BTreeMap<String, u64>,
    /// Bytes dropped on a full transmit ring (never expected).
    pub tx_dropped: u64,
    /// Bytes lost because a board's UART receive FIFO was full.
    pub rx_overruns: u64,
    /// On the host clock: each board's own clock (its log's timestamps) against the host's.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub board_clocks: BTreeMap<String, BoardClock>,
}

impl ClockFigures {
    /// No figures yet, on `clock`.
    pub fn on(clock: Clock) -> ClockFigures {
        ClockFigures {
            clock: Some(clock),
            ..ClockFigures::default()
        }
    }

    /// The run's clock (`virtual` when the report does not say).
    pub fn clock(&self) -> Clock {
        self.clock.unwrap_or(Clock::Virtual)
    }

    /// Sets the run time covered and the wall time it took.
    pub fn finish(&mut self, run_ns: u64, wall: std::time::Duration) {
        self.run_ns = run_ns;
        self.wall_ns = wall.as_nanos() as u64;
        self.real_time_factor = if self.wall_ns > 0 {
            run_ns as f64 / self.wall_ns as f64
        } else {
            0.0
        };
    }
}

/// A board's own clock measured against the host's over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BoardClock {
    /// The board's time between its first and last timestamped lines, ns.
    pub board_ns: u64,
    /// The host's time between reading them, ns.
    pub host_ns: u64,
    /// (board − host) / host, percent: negative when the board's clock runs slow.
    pub drift_pct: f64,
}
