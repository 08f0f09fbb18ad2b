//! Scenarios: specification files and the runner that executes them.
//!
//! `spec` parses `specs/*.toml`; `run` boots the QEMU boards in lockstep with the rig's one
//! virtual clock, wires them with emulated boards onto the bus, the AX-12 buses and the I/O
//! links, runs the plant, records the trace and checks the expectations into a `report.json`.
pub mod chassis_plant;
pub mod file_error;
pub mod ia;
pub mod judge;
pub mod match_plant;
pub mod match_spec;
pub mod motion_spec;
pub mod plant;
pub mod power_plant;
pub mod power_spec;
pub mod referee;
pub mod replay;
pub mod report;
pub mod run;
pub mod spec;
pub mod sweep;
pub mod trace;

pub use file_error::FileError;
pub use report::Report;
pub use run::{run, ClockFigures, Fate, Observer, RunError, RunOptions, RunProgress};
pub use spec::{Scenario, SpecError};
