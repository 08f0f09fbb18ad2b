//! defmt over RTT, decoded in one place for the real probe and the fake: the image's defmt
//! table (`defmt-decoder`), a stream decoder fed with what `rtt_read` returns, one
//! [`LogLine`] per frame.
use std::path::PathBuf;

use defmt_decoder::{DecodeError, StreamDecoder, Table};

use crate::{error::ProbeError, BoardProbe, Elf};

/// Why the log could not be streamed.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The image's defmt table does not parse.
    #[error("the defmt table of {path} does not parse: {source} (rebuild the image with the defmt version the rig uses, 1.x)")]
    Table {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The image has no defmt table.
    #[error("{path} has no defmt table (.defmt section): it does not log with defmt")]
    NoTable { path: PathBuf },
    /// The probe failed.
    #[error(transparent)]
    Probe(#[from] ProbeError),
}

/// One decoded defmt frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// The firmware's timestamp as defmt shows it (`bsp`: µs since reset), if any.
    pub timestamp: Option<String>,
    /// The level (`INFO`, `WARN`, ...), if the frame has one.
    pub level: Option<String>,
    /// The formatted message.
    pub message: String,
}

impl std::fmt::Display for LogLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(t) = &self.timestamp {
            write!(f, "{t} ")?;
        }
        if let Some(l) = &self.level {
            write!(f, "{l:<5} ")?;
        }
        f.write_str(&self.message)
    }
}

/// What [`stream`] saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamStats {
    /// Frames decoded.
    pub frames: usize,
    /// Bytes read from RTT.
    pub bytes: usize,
    /// Stretches of bytes that were not a defmt frame (the decoder resynchronised after each).
    pub malformed: usize,
}

/// An image's defmt table.
pub struct DefmtTable {
    table: Table,
}

impl DefmtTable {
    /// The defmt table of `elf`.
    pub fn of(elf: &Elf) -> Result<Self, LogError> {
        let table = Table::parse(elf.bytes())
            .map_err(|e| LogError::Table {
                path: elf.path().to_path_buf(),
                source: e.into(),
            })?
            .ok_or_else(|| LogError::NoTable {
                path: elf.path().to_path_buf(),
            })?;
        Ok(Self { table })
    }

    /// A decoder for a byte stream of this table's frames.
    pub fn decoder(&self) -> Decoder<'_> {
        Decoder {
            inner: self.table.new_stream_decoder(),
        }
    }
}

/// Decodes a defmt byte stream fed in pieces.
pub struct Decoder<'t> {
    inner: Box<dyn StreamDecoder + Send + Sync + 't>,
}

impl Decoder<'_> {
    /// Feeds `bytes`; returns the frames now complete, and how many malformed stretches.
    pub fn feed(&mut self, bytes: &[u8]) -> (Vec<LogLine>, usize) {
        self.inner.received(bytes);
        let mut lines = Vec::new();
        let mut malformed = 0;
        loop {
            match self.inner.decode() {
                Ok(frame) => lines.push(LogLine {
                    timestamp: frame.display_timestamp().map(|t| t.to_string()),
                    level: frame.level().map(|l| l.as_str().to_uppercase()),
                    message: frame.display_message().to_string(),
                }),
                Err(DecodeError::UnexpectedEof) => break,
                Err(DecodeError::Malformed) => malformed += 1,
            }
        }
        (lines, malformed)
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
    let control_block = elf.rtt_control_block().ok_or_else(|| ProbeError::NoRtt {
        path: elf.path().to_path_buf(),
    })?;
    let table = DefmtTable::of(elf)?;
    let mut decoder = table.decoder();
    probe.rtt_attach(control_block)?;
    let mut stats = StreamStats::default();
    let mut buf = [0u8; 1024];
    while keep_going() {
        let n = probe.rtt_read(&mut buf)?;
        if n == 0 {
            if until_idle {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
            continue;
        }
        stats.bytes += n;
        let (lines, malformed) = decoder.feed(&buf[..n]);
        stats.malformed += malformed;
        for line in &lines {
            on_line(line);
        }
        stats.frames += lines.len();
    }
    Ok(stats)
}
