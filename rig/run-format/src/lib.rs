//! # run-format: the files of a run directory, one definition
//!
//! Every writer of a run directory (the scenario runner, `rig record`, `rig replay`, the bench)
//! and every reader (`rig-reports`, replay, the suites) uses these types, so `report.json`,
//! `trace.jsonl`, `frames.jsonl` and `logs/<node>.jsonl` have one shape, versioned by [`FORMAT_VERSION`] and
//! described by the JSON Schemas in `specs/run-format/` (generated from these types:
//! `just schemas`).
//!
//! **Times** are whole nanoseconds (`u64`, fields ending in `_ns`) of a named [`Clock`]: the
//! rig's virtual clock (lockstep runs), the host's (bench runs, recordings) or a board's own
//! timer (figures a board measured about itself). They are converted to µs or ms for people
//! at the edge only ([`clock::us`], [`clock::ms`]).
//!
//! Beside the types, the computations every reader and writer must agree on live here once:
//! question/answer pairing on the wire ([`exchange`]) and latency statistics ([`stats`]).
pub mod clock;
pub mod dir;
pub mod error;
pub mod exchange;
pub mod frame;
pub mod game;
pub mod jsonl;
pub mod log;
pub mod motion;
pub mod report;
pub mod schema;
pub mod stats;
pub mod wire;

pub use clock::Clock;
pub use dir::{RunFiles, FRAMES, REPORT, TRACE};
pub use error::FormatError;
pub use frame::Frame;
pub use report::Report;
pub use wire::WireByte;

/// The version of the run directory's format this crate writes (`format_version` in
/// `report.json`). Version 1 (no `format_version` field) stored times as `f64` µs; version 2
/// stores whole ns with a named clock; version 3 does so in the assertions too (`unit = "ns"`
/// and their `clock`; version 2's carry ms and µs with their unit, and still read as they
/// are: each assertion names its unit); version 4 adds the referee's `match` object (absent
/// from other runs, so versions 2 and 3 read unchanged).
pub const FORMAT_VERSION: u32 = 4;

/// The oldest `format_version` this crate reads.
pub const OLDEST_READABLE: u32 = 2;
