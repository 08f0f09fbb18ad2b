//! The rig's AX-12 models served on a serial port: a real MF board on the bench drives
//! emulated servos through a USB half-duplex adapter (`rig ax12 --port PATH --ids 7,8`).
//!
//! The servos are `emulators::Ax12Bus`, the same models the QEMU scenarios use, on host time
//! (µs since the server started): instruction packets in, status packets out after each
//! servo's return delay, with the ROBOTIS e-manual's behaviour (status return level, silence on
//! broadcast, checksum errors, REG_WRITE/ACTION, SYNC_WRITE).
//!
//! Half-duplex adapters hear their own transmission: with `echo` the server drops, from what it
//! reads, the bytes it has just written.
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use emulators::Ax12Bus;
use serialport::SerialPort;

use crate::echo::EchoFilter;
use crate::serial::READ_TIMEOUT;
use crate::BenchError;

/// What a server did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeStats {
    /// Bytes read from the port (echo excluded).
    pub bytes_in: u64,
    /// Status packets written.
    pub replies: u64,
    /// Bytes written.
    pub bytes_out: u64,
    /// Echoed bytes dropped.
    pub echo_dropped: u64,
    /// Bytes that should have been our echo but were not (someone else drove the line).
    pub echo_mismatches: u64,
}

/// The AX-12 models on one port.
pub struct Ax12Server {
    bus: Ax12Bus,
    echo: EchoFilter,
    stats: ServeStats,
}

impl Ax12Server {
    /// Serves `bus`; `echo`: the adapter hears its own transmission.
    pub fn new(bus: Ax12Bus, echo: bool) -> Self {
        Ax12Server {
            bus,
            echo: EchoFilter::new(echo),
            stats: ServeStats::default(),
        }
    }

    /// The servos.
    pub fn bus(&self) -> &Ax12Bus {
        &self.bus
    }

    /// What was done so far.
    pub fn stats(&self) -> ServeStats {
        ServeStats {
            echo_dropped: self.echo.dropped,
            echo_mismatches: self.echo.mismatches,
            ..self.stats
        }
    }

    /// Bytes read from the port whose last one arrived at `now_us`.
    pub fn on_read(&mut self, bytes: &[u8], now_us: u64) {
        let fresh = self.echo.filter(bytes);
        self.stats.bytes_in += fresh.len() as u64;
        if !fresh.is_empty() {
            self.bus.on_bytes(&fresh, now_us);
        }
    }

    /// Steps the servos to `now_us`; returns the status packets due by then (to write at once).
    pub fn due(&mut self, now_us: u64) -> Vec<u8> {
        self.bus.step(now_us);
        let packets = self.bus.poll_packets(now_us);
        self.stats.replies += packets.len() as u64;
        let out = packets.concat();
        self.stats.bytes_out += out.len() as u64;
        self.echo.sent(&out);
        out
    }

    /// Serves on `port` (named `path` in errors) until `stop` is set, on host time from now.
    /// A port that fails (unplugged) ends the service with [`BenchError::Vanished`].
    pub fn serve(
        &mut self,
        port: &mut dyn SerialPort,
        path: &Path,
        stop: &AtomicBool,
    ) -> Result<ServeStats, BenchError> {
        let t0 = Instant::now();
        let now_us = || t0.elapsed().as_micros() as u64;
        let vanished = |source: std::io::Error| BenchError::Vanished {
            path: PathBuf::from(path),
            source,
        };
        let mut buf = [0u8; 256];
        while !stop.load(Ordering::Relaxed) {
            // Wait for bytes, but no longer than until the next reply is due.
            let wait = self
                .bus
                .next_reply_due()
                .map_or(READ_TIMEOUT, |due| {
                    Duration::from_micros(due.saturating_sub(now_us()))
                })
                .clamp(Duration::from_micros(50), READ_TIMEOUT);
            port.set_timeout(wait).map_err(|e| vanished(e.into()))?;
            match port.read(&mut buf) {
                // A read of nothing after poll said readable: the other end hung up.
                Ok(0) => {
                    return Err(vanished(std::io::Error::new(
                        ErrorKind::UnexpectedEof,
                        "hung up",
                    )))
                }
                Ok(n) => self.on_read(&buf[..n], now_us()),
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(vanished(e)),
            }
            let out = self.due(now_us());
            if !out.is_empty() {
                port.write_all(&out).map_err(vanished)?;
                port.flush().map_err(vanished)?;
            }
        }
        Ok(self.stats())
    }
}
