//! defmt over RTT: what `rtt_read` returns, fed to the rig's one defmt stream decoder
//! ([`rig_qemu::Splitter`], which QEMU boards' logs go through too), one [`LogLine`] per
//! frame, the same for the real probe and the fake.
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig_qemu::{Firmware, LineSource, Splitter};

pub use rig_qemu::{LogLevel, LogLine};

use crate::{error::ProbeError, BoardProbe, Elf};

/// Why the log could not be streamed.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The image's defmt table is missing or does not parse.
    #[error(transparent)]
    Table(#[from] rig_qemu::FirmwareError),
    /// The probe failed.
    #[error(transparent)]
    Probe(#[from] ProbeError),
}

/// What was read and decoded so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamStats {
    /// Frames decoded.
    pub frames: usize,
    /// Bytes read from RTT.
    pub bytes: usize,
    /// Stretches of bytes that were not a defmt frame (the decoder resynchronised after each).
    pub malformed: usize,
}

/// A board's defmt log over RTT: the image's control block and defmt table, read in pieces
/// once attached.
pub struct RttLog {
    control_block: u64,
    splitter: Splitter,
    started: Instant,
    stats: StreamStats,
}

impl RttLog {
    /// The log of `elf` (its RTT control block, its defmt table); lines are stamped with the
    /// host time since `started`. Nothing touches a probe yet.
    pub fn new(elf: &Elf, started: Instant) -> Result<Self, LogError> {
        let control_block = elf.rtt_control_block().ok_or_else(|| ProbeError::NoRtt {
            path: elf.path().to_path_buf(),
        })?;
        let firmware = Arc::new(Firmware::load(elf.path())?);
        Ok(Self {
            control_block,
            splitter: Splitter::new(firmware),
            started,
            stats: StreamStats::default(),
        })
    }

    /// Attaches `probe` to the control block (fails until the firmware's startup has
    /// written it).
    pub fn attach(&self, probe: &mut dyn BoardProbe) -> Result<(), ProbeError> {
        probe.rtt_attach(self.control_block)
    }

    /// One read of the up-channel: the bytes read (0: nothing new) and the lines they
    /// completed, malformed stretches among them. A read that fails loses nothing decoded
    /// before it.
    pub fn poll(
        &mut self,
        probe: &mut dyn BoardProbe,
    ) -> Result<(usize, Vec<LogLine>), ProbeError> {
        let mut buf = [0u8; 1024];
        let n = probe.rtt_read(&mut buf)?;
        if n == 0 {
            return Ok((0, Vec::new()));
        }
        self.stats.bytes += n;
        let host_us = self.started.elapsed().as_micros() as u64;
        let lines = self.splitter.feed(&buf[..n], host_us);
        for line in &lines {
            match line.source {
                LineSource::Malformed => self.stats.malformed += 1,
                _ => self.stats.frames += 1,
            }
        }
        Ok((n, lines))
    }

    /// What was read so far.
    pub fn stats(&self) -> StreamStats {
        self.stats
    }

    /// The instant the lines' host times count from.
    pub fn started(&self) -> Instant {
        self.started
    }
}

/// Attaches to `elf`'s RTT control block on `probe` and hands every decoded line to `on_line`
/// until `keep_going` says stop (the CLI stops on Ctrl-C) or, with `until_idle`, until a read
/// returns nothing (the fake's buffer is drained).
pub fn stream(
    probe: &mut dyn BoardProbe,
    elf: &Elf,
    mut on_line: impl FnMut(&LogLine),
    mut keep_going: impl FnMut() -> bool,
    until_idle: bool,
) -> Result<StreamStats, LogError> {
    let mut log = RttLog::new(elf, Instant::now())?;
    log.attach(probe)?;
    while keep_going() {
        let (n, lines) = log.poll(probe)?;
        lines.iter().for_each(&mut on_line);
        if n == 0 {
            if until_idle {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    Ok(log.stats())
}
