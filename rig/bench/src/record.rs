//! `rig record --port PATH --out DIR`: a bus trace captured from a serial adapter on whatever is
//! connected (a real robot's bus, a bench board), in the format of the QEMU runs, so the same
//! tools read it: `trace.jsonl` (every byte), `frames.jsonl` (decoded with the firmware's own
//! protocol crate), `golden.txt`, `report.json`, then `bus.vcd` and `report.html`.
//!
//! **Clock.** Host time, µs since the recording started (a sniffer cannot stop the robot's
//! clock). Bytes arrive in chunks; a chunk's last byte is stamped as ending when the read
//! returned, the ones before it one character time earlier each (back to back, as a UART
//! sends a frame). The stamps are therefore late by the adapter's and the kernel's latency (up
//! to 1 ms on a USB adapter in low-latency mode, 16 ms without): `report.json` names the clock
//! `host` and says so.
//!
//! **Nothing recorded is lost.** `trace.jsonl` is written and flushed as bytes arrive; the
//! decoded files are written when the recording ends, whether by Ctrl-C or because the port
//! went away (unplugged), in which case the error comes after the files are written.
use std::fs::File;
use std::io::{BufWriter, ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use bus_hub::{NodeId, WireEvent, WireFlags};
use serialport::SerialPort;

use crate::BenchError;

/// The name of the recorded node in the trace: the line as the adapter hears it.
pub const NODE: &str = "port";

/// What a recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Bytes heard.
    pub bytes: usize,
    /// Frames decoded.
    pub frames: usize,
    /// Decode errors.
    pub decode_errors: usize,
    /// Host time recorded, s.
    pub seconds: f64,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The port failed.
    #[error(transparent)]
    Port(#[from] BenchError),
    /// The port failed after some bytes were recorded: they are in the files.
    #[error("{source} (the {bytes} bytes recorded until then are in {dir})")]
    PortAfter {
        /// What happened to the port.
        source: BenchError,
        /// Bytes recorded.
        bytes: usize,
        /// Where they are.
        dir: PathBuf,
    },
    /// The run directory holds another run's files, which the reports would mix in.
    #[error("{dir} holds another run ({what}): choose another --out, or remove it")]
    OtherRun {
        /// The run directory.
        dir: PathBuf,
        /// What is there.
        what: String,
    },
    /// A file could not be written.
    #[error("{path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The reports could not be built from the files.
    #[error("the reports of {dir}: {source}")]
    Reports {
        /// The run directory.
        dir: PathBuf,
        /// What failed.
        #[source]
        source: rig_reports::Error,
    },
}

/// Records `port` (named `path`, at `baud` 8N1) into `out` until `stop` is set or the port
/// goes away.
pub fn record(
    port: &mut dyn SerialPort,
    path: &Path,
    baud: u32,
    out: &Path,
    stop: &AtomicBool,
) -> Result<Recording, RecordError> {
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RecordError::Write { path, source }
    };
    // A recording has no servos and no firmware logs: files of another run would show in its
    // report as its own.
    let foreign: Vec<&str> = ["servos.csv", "logs"]
        .into_iter()
        .filter(|f| out.join(f).exists())
        .collect();
    if !foreign.is_empty() {
        return Err(RecordError::OtherRun {
            dir: out.to_path_buf(),
            what: foreign.join(", "),
        });
    }
    std::fs::create_dir_all(out).map_err(write_err(out))?;
    let trace_path = out.join("trace.jsonl");
    let mut trace = BufWriter::new(File::create(&trace_path).map_err(write_err(&trace_path))?);
    let line = bus_protocol::LineConfig::with_baud(baud);
    let char_ns = line.char_time_ns();
    let t0 = Instant::now();
    let mut events: Vec<WireEvent> = Vec::new();
    let mut buf = [0u8; 512];
    let mut failure = None;
    while !stop.load(Ordering::Relaxed) {
        match port.read(&mut buf) {
            // A read of nothing after poll said readable: the other end hung up.
            Ok(0) => {
                failure = Some(BenchError::Vanished {
                    path: path.to_path_buf(),
                    source: std::io::Error::new(ErrorKind::UnexpectedEof, "hung up"),
                });
                break;
            }
            Ok(n) => {
                let end = t0.elapsed().as_nanos() as u64;
                let first = events.len();
                for (k, &byte) in buf[..n].iter().enumerate() {
                    let end_ns = end.saturating_sub((n - 1 - k) as u64 * char_ns);
                    // Never before the previous byte's end: chunks do not overlap on the wire.
                    let floor = events.last().map_or(0, |e: &WireEvent| e.end_ns + char_ns);
                    let end_ns = end_ns.max(floor);
                    events.push(WireEvent {
                        node: NodeId(0),
                        byte,
                        line: byte,
                        start_ns: end_ns - char_ns.min(end_ns),
                        end_ns,
                        flags: WireFlags::NONE,
                    });
                }
                let names = [NODE.to_string()];
                for row in &rig_scenario::trace::bytes(&events[first..], &names) {
                    run_format::jsonl::append(&mut trace, row).map_err(write_err(&trace_path))?;
                }
                trace.flush().map_err(write_err(&trace_path))?;
            }
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {}
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(source) => {
                failure = Some(BenchError::Vanished {
                    path: path.to_path_buf(),
                    source,
                });
                break;
            }
        }
    }
    drop(trace);
    let seconds = t0.elapsed().as_secs_f64();
    let recording = finish(out, &events, baud, char_ns, seconds)?;
    match failure {
        None => Ok(recording),
        Some(source) => Err(RecordError::PortAfter {
            source,
            bytes: recording.bytes,
            dir: out.to_path_buf(),
        }),
    }
}

/// Writes the decoded files of `events` and the reports.
fn finish(
    out: &Path,
    events: &[WireEvent],
    baud: u32,
    char_ns: u64,
    seconds: f64,
) -> Result<Recording, RecordError> {
    let names = [NODE.to_string()];
    let decoded = rig_scenario::trace::decode(events, &names, char_ns);
    let write = |name: &str, text: String| -> Result<PathBuf, RecordError> {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|source| RecordError::Write {
            path: path.clone(),
            source,
        })?;
        Ok(path)
    };
    let format_err = |e: run_format::FormatError| RecordError::Write {
        path: e.path().to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    };
    run_format::jsonl::write(&out.join(run_format::FRAMES), &decoded.frames).map_err(format_err)?;
    let errors = decoded.frames.iter().filter(|f| f.error).count();
    let frames = decoded.frames.len() - errors;
    // A recording judges nothing and cannot know what was asked of whom: no assertions, no
    // pass or fail to claim, no timeouts to count (a sniffer does not know the poll plan).
    let mut report = run_format::Report::new("record", run_format::Clock::Host);
    report.bus = run_format::report::BusHealth {
        frames,
        decode_errors: errors,
        ..Default::default()
    };
    report.lines = vec![run_format::report::Line {
        name: run_format::wire::BUS.into(),
        baud,
        chars: events.len(),
    }];
    report.clock.finish(
        events.last().map_or(0, |e| e.end_ns),
        std::time::Duration::from_secs_f64(seconds),
    );
    report.warnings.push(
        "a recording: wire times are host time when the adapter delivered each chunk, late by its latency (up to 1 ms on a USB adapter in low-latency mode); nothing is judged"
            .into(),
    );
    run_format::dir::write_report(out, &report).map_err(format_err)?;
    let mut files = vec![
        out.join(run_format::TRACE),
        out.join(run_format::FRAMES),
        write("golden.txt", rig_scenario::trace::golden(&decoded.frames))?,
        out.join(run_format::REPORT),
    ];
    let written = rig_reports::write_all(out).map_err(|source| RecordError::Reports {
        dir: out.to_path_buf(),
        source,
    })?;
    files.push(written.vcd);
    files.push(written.html);
    Ok(Recording {
        bytes: events.len(),
        frames,
        decode_errors: errors,
        seconds,
        files,
    })
}
