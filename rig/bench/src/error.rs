//! What can go wrong on the bench, each with the port it concerns and, where one exists, the fix.
use std::path::PathBuf;

/// A bench error.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The port does not exist.
    #[error(
        "{path}: no such serial port (plugged in? `ls /dev/serial/by-id/` lists the adapters)"
    )]
    Missing {
        /// The port.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: serialport::Error,
    },
    /// Another program holds the port.
    #[error("{path}: the port is busy: another program has it open (`fuser -v {path}` names it)")]
    Busy {
        /// The port.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: serialport::Error,
    },
    /// The port exists but cannot be opened or set up as asked.
    #[error("{path}: cannot open the port at {baud} baud 8N1: {source}")]
    Open {
        /// The port.
        path: PathBuf,
        /// The baud rate asked for.
        baud: u32,
        /// What the system said.
        #[source]
        source: serialport::Error,
    },
    /// RTS as the RS485 driver enable was asked for, but the port's driver has no kernel RS485
    /// mode.
    #[error(
        "{path}: the driver has no RS485 mode (TIOCSRS485): use an adapter that switches its \
         driver by itself (most USB-RS485 adapters do) and drop `rts_driver_enable`"
    )]
    NoRs485 {
        /// The port.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// Reading or writing failed while the port was in use (unplugged mid-run).
    #[error("{path}: the port went away while in use: {source}")]
    Vanished {
        /// The port.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}
