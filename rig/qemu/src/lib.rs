//! Runs board firmware under QEMU for the rig.
//!
//! A [`Firmware`] is a checked ELF (Cortex-M, with a defmt table); a [`QemuBoard`] is one QEMU
//! `lm3s6965evb` instance booting it under instruction counting ([`Timing`]), with its three
//! UARTs on Unix sockets in a private run directory ([`RunDir`]) and its defmt log decoded
//! live into [`LogLine`]s. Dropping a `QemuBoard` stops QEMU and removes the run directory,
//! also when the caller panics; QEMU also dies with the rig (`PR_SET_PDEATHSIG`).
mod board;
mod defmt_log;
mod firmware;
mod lockstep_io;
mod plugin;
mod rundir;

pub use board::{BoardConfig, Exit, QemuBoard, QemuError, Timing, Uart};
pub use defmt_log::{Drift, LineSource, LogLevel, LogLine, Splitter};
pub use firmware::{Firmware, FirmwareError};
pub use io_link::{BoardKind, FromBoard, Straps};
pub use lockstep;
pub use lockstep_io::{InjectError, LockstepIo};
pub use plugin::{check_qemu, find_plugin, MIN_QEMU, PLUGIN_FILE};
pub use rundir::RunDir;
