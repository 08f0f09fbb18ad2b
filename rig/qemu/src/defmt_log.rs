//! Live decoding of a board's defmt stream into log lines: QEMU's stdout here, a real board's
//! RTT up-channel on the bench (`rig_probe::defmt_log`), through the one [`Splitter`].
//!
//! QEMU writes some warnings of its own to the same stdout ("The guest is now late by ...").
//! With defmt's default rzcobs encoding every frame ends with `0x00`, so the stream is split
//! on zeros first: a chunk that does not decode and reads as text is reported as a QEMU line,
//! anything else as a malformed frame. Nothing is silently dropped.
use std::io::Read;
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::Instant;

use defmt_decoder::{DecodeError, Encoding};

use crate::Firmware;

/// Severity of a log line (defmt's levels).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    /// `defmt::trace!`
    Trace,
    /// `defmt::debug!`
    Debug,
    /// `defmt::info!`
    Info,
    /// `defmt::warn!`
    Warn,
    /// `defmt::error!`
    Error,
}

impl LogLevel {
    fn from_defmt(level: defmt_parser::Level) -> Self {
        match level {
            defmt_parser::Level::Trace => LogLevel::Trace,
            defmt_parser::Level::Debug => LogLevel::Debug,
            defmt_parser::Level::Info => LogLevel::Info,
            defmt_parser::Level::Warn => LogLevel::Warn,
            defmt_parser::Level::Error => LogLevel::Error,
        }
    }

    /// Upper-case name, as printed.
    pub fn as_str(self) -> &'static str {
        match self {
            LogLevel::Trace => "TRACE",
            LogLevel::Debug => "DEBUG",
            LogLevel::Info => "INFO",
            LogLevel::Warn => "WARN",
            LogLevel::Error => "ERROR",
        }
    }
}

/// What produced a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineSource {
    /// A decoded defmt frame.
    Firmware,
    /// Text QEMU itself printed on the stream.
    Qemu,
    /// Bytes that decode neither as defmt nor as text.
    Malformed,
    /// A note the rig wrote into the board's log (where a log read through a probe stopped,
    /// and why).
    Rig,
}

/// One decoded log line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine {
    /// Host time since QEMU was started, µs.
    pub host_us: u64,
    /// The firmware's own timestamp (guest time since reset), µs.
    pub guest_us: Option<u64>,
    /// The level, for firmware lines.
    pub level: Option<LogLevel>,
    /// The formatted message.
    pub message: String,
    /// The module path of the log statement, when known.
    pub module: Option<String>,
    /// Where the line came from.
    pub source: LineSource,
    /// The statement's named values, as data: each parameter of the defmt format string that
    /// follows a `key=` (`latency q_end={=u64} a_start={=u64}` gives `q_end` and `a_start`),
    /// with its value as defmt displays it. Read them with [`LogLine::field`], never by
    /// parsing `message`. Empty for lines that are not defmt frames.
    pub fields: Vec<(String, String)>,
}

impl LogLine {
    /// The value of the named parameter `key` ([`LogLine::fields`]).
    pub fn field(&self, key: &str) -> Option<&str> {
        self.fields
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// [`LogLine::field`] as an integer.
    pub fn field_u64(&self, key: &str) -> Option<u64> {
        self.field(key)?.parse().ok()
    }

    /// [`LogLine::field`] as a number.
    pub fn field_f64(&self, key: &str) -> Option<f64> {
        self.field(key)?.parse().ok()
    }

    /// The statement's first word (`latency`, `motion`, `boot`): what kind of line it is.
    pub fn tag(&self) -> &str {
        self.message.split_whitespace().next().unwrap_or("")
    }
}

/// The named parameters of `frame` (see [`LogLine::fields`]): the format string's fragments,
/// each parameter keyed by the `key=` that ends the literal before it.
fn fields_of(frame: &defmt_decoder::Frame<'_>) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut key: Option<String> = None;
    for (fragment, shown) in frame.fragments().into_iter().zip(frame.display_fragments()) {
        match fragment {
            defmt_parser::Fragment::Literal(lit) => {
                key = lit
                    .rsplit(char::is_whitespace)
                    .next()
                    .and_then(|w| w.strip_suffix('='))
                    .filter(|k| !k.is_empty())
                    .map(str::to_string);
            }
            defmt_parser::Fragment::Parameter(_) => {
                if let Some(k) = key.take() {
                    out.push((k, shown));
                }
            }
        }
    }
    out
}

impl std::fmt::Display for LogLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.source, self.guest_us) {
            (LineSource::Firmware, Some(t)) => {
                write!(f, "{:>4}.{:06}", t / 1_000_000, t % 1_000_000)?
            }
            (LineSource::Firmware, None) => write!(f, "{:>11}", "-")?,
            (LineSource::Qemu, _) => write!(f, "{:>11}", "qemu")?,
            (LineSource::Malformed, _) => write!(f, "{:>11}", "??")?,
            (LineSource::Rig, _) => write!(f, "{:>11}", "rig")?,
        }
        let level = self.level.map_or("", LogLevel::as_str);
        write!(f, " {level:<5} {}", self.message)
    }
}

/// How guest time (the firmware's timestamps) moved against host time over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    /// Guest time between the first and the last timestamped line, µs.
    pub guest_us: u64,
    /// Host time between the same two lines, µs.
    pub host_us: u64,
}

impl Drift {
    /// From the first and last timestamped lines of a run, if there are two.
    pub fn between(first: &LogLine, last: &LogLine) -> Option<Drift> {
        let (g0, g1) = (first.guest_us?, last.guest_us?);
        (g1 > g0).then(|| Drift {
            guest_us: g1 - g0,
            host_us: last.host_us.saturating_sub(first.host_us),
        })
    }

    /// Guest minus host, µs (negative: guest time ran slower).
    pub fn offset_us(&self) -> i64 {
        self.guest_us as i64 - self.host_us as i64
    }

    /// The offset relative to host time, in percent.
    pub fn percent(&self) -> f64 {
        if self.host_us == 0 {
            return 0.0;
        }
        self.offset_us() as f64 * 100.0 / self.host_us as f64
    }
}

impl std::fmt::Display for Drift {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "guest {:.3} s vs host {:.3} s: drift {:+.1} ms ({:+.2} %)",
            self.guest_us as f64 / 1e6,
            self.host_us as f64 / 1e6,
            self.offset_us() as f64 / 1e3,
            self.percent()
        )
    }
}

/// Reads `stream` to its end, sending one [`LogLine`] per frame. Returns when the stream
/// closes (QEMU exited) or the receiver is gone.
pub(crate) fn pump(
    firmware: Arc<Firmware>,
    mut stream: impl Read,
    started: Instant,
    out: Sender<LogLine>,
) {
    let mut splitter = Splitter::new(firmware);
    let mut buf = [0u8; 4096];
    loop {
        let n = match stream.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        let host_us = started.elapsed().as_micros() as u64;
        for line in splitter.feed(&buf[..n], host_us) {
            if out.send(line).is_err() {
                return;
            }
        }
    }
    let host_us = started.elapsed().as_micros() as u64;
    for line in splitter.finish(host_us) {
        let _ = out.send(line);
    }
}

/// Turns a defmt byte stream, fed in pieces as it arrives, into log lines; see the module docs.
pub struct Splitter {
    firmware: Arc<Firmware>,
    pending: Vec<u8>,
}

impl Splitter {
    /// A decoder for `firmware`'s frames.
    pub fn new(firmware: Arc<Firmware>) -> Self {
        Splitter {
            firmware,
            pending: Vec::new(),
        }
    }

    /// Feeds the bytes that arrived at `host_us`; returns the lines now complete.
    pub fn feed(&mut self, bytes: &[u8], host_us: u64) -> Vec<LogLine> {
        self.pending.extend_from_slice(bytes);
        let mut lines = Vec::new();
        match self.firmware.table().encoding() {
            Encoding::Rzcobs => {
                while let Some(end) = self.pending.iter().position(|&b| b == 0) {
                    let chunk: Vec<u8> = self.pending.drain(..=end).collect();
                    lines.extend(self.decode_chunk(&chunk, host_us));
                }
            }
            _ => {
                let mut decoder = self.firmware.table().new_stream_decoder();
                decoder.received(&self.pending);
                self.pending.clear();
                loop {
                    match decoder.decode() {
                        Ok(frame) => lines.push(self.line(&frame, host_us)),
                        Err(DecodeError::UnexpectedEof) => break,
                        Err(DecodeError::Malformed) => {
                            lines.push(other(host_us, LineSource::Malformed, "malformed frame"));
                            break;
                        }
                    }
                }
            }
        }
        lines
    }

    /// Whatever is left when the stream closes: QEMU's buffered text, typically.
    pub fn finish(&mut self, host_us: u64) -> Vec<LogLine> {
        let rest = std::mem::take(&mut self.pending);
        if rest.is_empty() {
            return Vec::new();
        }
        text_lines(&rest, host_us).unwrap_or_else(|| {
            vec![other(
                host_us,
                LineSource::Malformed,
                &format!("{} trailing bytes that are not a defmt frame", rest.len()),
            )]
        })
    }

    fn decode_chunk(&self, chunk: &[u8], host_us: u64) -> Vec<LogLine> {
        let mut decoder = self.firmware.table().new_stream_decoder();
        decoder.received(chunk);
        if let Ok(frame) = decoder.decode() {
            return vec![self.line(&frame, host_us)];
        }
        let body = &chunk[..chunk.len().saturating_sub(1)];
        if body.is_empty() {
            return Vec::new();
        }
        // Text QEMU wrote may be glued to the front of a frame: peel it off and retry.
        if let Some(nl) = body.iter().rposition(|&b| b == b'\n') {
            if let Some(mut lines) = text_lines(&body[..=nl], host_us) {
                let mut rest = body[nl + 1..].to_vec();
                if !rest.is_empty() {
                    rest.push(0);
                    lines.extend(self.decode_chunk(&rest, host_us));
                }
                return lines;
            }
        }
        vec![other(
            host_us,
            LineSource::Malformed,
            &format!("{} bytes that are not a defmt frame", body.len()),
        )]
    }

    fn line(&self, frame: &defmt_decoder::Frame<'_>, host_us: u64) -> LogLine {
        let guest_us = frame
            .display_timestamp()
            .and_then(|t| parse_seconds_us(&t.to_string()));
        LogLine {
            host_us,
            guest_us,
            level: frame.level().map(LogLevel::from_defmt),
            message: frame.display_message().to_string(),
            module: self
                .firmware
                .locations()
                .get(&frame.index())
                .map(|l| l.module.clone()),
            source: LineSource::Firmware,
            fields: fields_of(frame),
        }
    }
}

fn other(host_us: u64, source: LineSource, message: &str) -> LogLine {
    LogLine {
        host_us,
        guest_us: None,
        level: None,
        message: message.to_string(),
        module: None,
        source,
        fields: Vec::new(),
    }
}

/// Printable text, one line per `\n`, or `None` if `bytes` is not text.
fn text_lines(bytes: &[u8], host_us: u64) -> Option<Vec<LogLine>> {
    let text = std::str::from_utf8(bytes).ok()?;
    if text
        .chars()
        .any(|c| c.is_control() && c != '\n' && c != '\r' && c != '\t')
    {
        return None;
    }
    Some(
        text.lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(|l| other(host_us, LineSource::Qemu, l))
            .collect(),
    )
}

/// Parses defmt's `{=u64:us}` rendering, `"<seconds>.<micros:06>"`, back into µs.
fn parse_seconds_us(text: &str) -> Option<u64> {
    let (s, us) = text.trim().split_once('.')?;
    Some(s.parse::<u64>().ok()? * 1_000_000 + us.parse::<u64>().ok()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_defmt_seconds() {
        assert_eq!(parse_seconds_us("2.000145"), Some(2_000_145));
        assert_eq!(parse_seconds_us("0.000001"), Some(1));
        assert_eq!(parse_seconds_us("12"), None);
        assert_eq!(parse_seconds_us("a.b"), None);
    }

    #[test]
    fn text_is_recognised_and_binary_is_not() {
        let lines = text_lines(b"Warning: The guest is now late\n", 5).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].source, LineSource::Qemu);
        assert_eq!(lines[0].message, "Warning: The guest is now late");
        assert!(text_lines(&[0x05, 0x88, 0x1e], 5).is_none());
    }

    #[test]
    fn drift_is_guest_minus_host() {
        let at = |host_us, guest_us| LogLine {
            host_us,
            guest_us: Some(guest_us),
            level: None,
            message: String::new(),
            module: None,
            source: LineSource::Firmware,
            fields: Vec::new(),
        };
        let d = Drift::between(&at(1_000, 2_000_000), &at(4_001_000, 5_990_000)).unwrap();
        assert_eq!(d.guest_us, 3_990_000);
        assert_eq!(d.host_us, 4_000_000);
        assert_eq!(d.offset_us(), -10_000);
        assert!((d.percent() + 0.25).abs() < 1e-9);
    }
}
