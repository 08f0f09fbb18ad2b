//! A flashed board's defmt log over RTT, read through its debug probe while a bench run goes:
//! a thread of its own polls the probe (each read is a few USB transfers, which the bus loop
//! must not wait for) and hands the decoded lines over; the host loop takes them without
//! blocking ([`BoardLog`]). The run's `logs/<board>.log`, its `booted` check and the board's
//! own latency figures (the cross-check) then come from the real board as they do from QEMU.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rig_probe::defmt_log::RttLog;
use rig_probe::{BoardProbe, ProbeError};
use rig_qemu::{LineSource, LogLine};
use rig_scenario::run::host::BoardLog;

/// How long after reset the firmware may take to set up its RTT control block.
const ATTACH_TIMEOUT: Duration = Duration::from_secs(2);
/// Between two reads of the probe.
const POLL: Duration = Duration::from_millis(10);
/// Reads of at most 1 KB each after the stop: the up-channel's buffer (defmt-rtt's 1 KB) many
/// times over.
const MAX_READS_AFTER_STOP: usize = 64;

/// What the reader thread hands over.
enum Event {
    Line(LogLine),
    /// The log stopped: why.
    Lost(String),
}

/// Why a board's log did not show its boot line.
#[derive(Debug, thiserror::Error)]
pub enum BootError {
    /// The log could not be read at all.
    #[error("its defmt log over RTT could not be read: {0}")]
    Lost(String),
    /// The log was read, without a boot line.
    #[error("it logged no boot line over RTT within {secs} s of reset (its log: {log}); is the image the one flashed, and does the board run (power, crystal)?")]
    NoBoot {
        /// Time allowed.
        secs: u64,
        /// What it logged.
        log: String,
    },
}

/// Log lines' messages on one line, for an error message.
pub(crate) fn joined(lines: &[LogLine]) -> String {
    lines
        .iter()
        .map(|l| l.message.as_str())
        .collect::<Vec<_>>()
        .join(" | ")
}

/// A board's RTT log, read by a thread of its own; see the module docs.
pub struct RttBoardLog {
    events: Receiver<Event>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    started: Instant,
    lost: bool,
}

impl RttBoardLog {
    /// Starts reading `log` on the board behind `probe` (flashed and running).
    pub fn start(
        board: &str,
        mut probe: Box<dyn BoardProbe + Send>,
        mut log: RttLog,
    ) -> std::io::Result<Self> {
        let started = log.started();
        let (tx, events) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let thread = std::thread::Builder::new()
            .name(format!("rtt-{board}"))
            .spawn(move || {
                let probe = probe.as_mut();
                let lost = |e: &dyn std::fmt::Display| tx.send(Event::Lost(e.to_string()));
                let deadline = Instant::now() + ATTACH_TIMEOUT;
                loop {
                    match log.attach(probe) {
                        Ok(()) => break,
                        // Not set up yet: the firmware's startup writes the control block.
                        Err(ProbeError::RttAttach { .. })
                            if Instant::now() < deadline && !stopping.load(Ordering::Relaxed) =>
                        {
                            std::thread::sleep(POLL)
                        }
                        Err(e) => {
                            let _ = lost(&e);
                            return;
                        }
                    }
                }
                // After the stop, reads go on until the buffer is empty (what was written
                // before the stop is not lost), but no longer than a firmware that never
                // stops logging allows.
                let mut reads_after_stop = 0;
                loop {
                    let last = stopping.load(Ordering::Relaxed);
                    if last {
                        reads_after_stop += 1;
                        if reads_after_stop > MAX_READS_AFTER_STOP {
                            return;
                        }
                    }
                    match log.poll(probe) {
                        Ok((n, lines)) => {
                            for line in lines {
                                if tx.send(Event::Line(line)).is_err() {
                                    return;
                                }
                            }
                            if n > 0 {
                                continue;
                            }
                        }
                        Err(e) => {
                            let _ = lost(&e);
                            return;
                        }
                    }
                    if last {
                        return;
                    }
                    std::thread::sleep(POLL);
                }
            })?;
        Ok(Self {
            events,
            stop,
            thread: Some(thread),
            started,
            lost: false,
        })
    }

    /// Waits up to `timeout` for the firmware's boot line (`boot ...`); returns the lines
    /// read so far, the boot line last.
    pub fn wait_for_boot(&mut self, timeout: Duration) -> Result<Vec<LogLine>, BootError> {
        let deadline = Instant::now() + timeout;
        let mut lines = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.events.recv_timeout(left) {
                Ok(Event::Line(line)) => {
                    let booted =
                        line.source == LineSource::Firmware && line.message.starts_with("boot ");
                    lines.push(line);
                    if booted {
                        return Ok(lines);
                    }
                }
                Ok(Event::Lost(why)) => return Err(BootError::Lost(why)),
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                    return Err(BootError::NoBoot {
                        secs: timeout.as_secs(),
                        log: joined(&lines),
                    })
                }
            }
        }
    }

    fn drain(&mut self) -> Vec<LogLine> {
        let mut lines = Vec::new();
        while let Ok(event) = self.events.try_recv() {
            match event {
                Event::Line(line) => lines.push(line),
                Event::Lost(why) => {
                    self.lost = true;
                    tracing::warn!(%why, "a board's RTT log stopped");
                    lines.push(LogLine {
                        host_us: self.started.elapsed().as_micros() as u64,
                        guest_us: None,
                        level: None,
                        message: format!("the RTT log stopped here: {why}"),
                        module: None,
                        source: LineSource::Rig,
                        fields: Vec::new(),
                    });
                }
            }
        }
        lines
    }

    /// Whether the log stopped early (its lines say where and why).
    pub fn lost(&self) -> bool {
        self.lost
    }

    fn stop_thread(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl BoardLog for RttBoardLog {
    fn poll(&mut self) -> Vec<LogLine> {
        self.drain()
    }

    fn finish(&mut self) -> Vec<LogLine> {
        self.stop_thread();
        self.drain()
    }
}

impl Drop for RttBoardLog {
    fn drop(&mut self) {
        self.stop_thread();
    }
}
