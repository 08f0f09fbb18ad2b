//! Replay: one side of a recorded bus trace played as the stimulus against firmware, and the
//! answers compared frame by frame (`rig replay RUN_DIR --as ia --out DIR`).
//!
//! - [`Script::from_run_dir`]: the IA's frames of a run directory (a QEMU run, a bench run, a
//!   `rig record` capture), each with its bytes as they crossed the wire and its start time;
//! - [`ReplayIa`]: a bus node that sends them at their recorded times and listens to nothing
//!   (the boards' answers are judged afterwards, from the new trace);
//! - [`compare`]: the recorded and replayed exchanges side by side: each question of the IA
//!   with the frames that answered it, their content and their latency, each on its own clock.
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use bus_protocol::{Address, Message};
use serde::Serialize;

use run_format::Clock;

use crate::ia::IaRecord;
use crate::trace::{TraceByte, TraceFrame};

/// One recorded frame of the IA, to play.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptFrame {
    /// When it went out in the recording, ns (of the new run: see [`Script::from_run_dir`]).
    pub at_ns: u64,
    /// Its bytes, as they crossed the wire.
    pub bytes: Vec<u8>,
    /// Whether a board answered it in the recording.
    pub answered: bool,
    /// The silence before it in the recording: from the end of the last frame on the bus
    /// (the answer to the previous question, or the previous question) to its start, ns.
    pub gap_ns: u64,
}

/// The frames to play, and how they were paced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Script {
    /// In time order.
    pub frames: Vec<ScriptFrame>,
    /// The recording's clock (`virtual`, `host`), from its `report.json`.
    pub clock: Clock,
    /// How long past its recorded time a question waits for the answer the recording had,
    /// ns (default: the protocol's 1 ms answer window; a bench's adapters need more). Then
    /// the replay goes on without it.
    pub answer_wait_ns: u64,
}

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A file of the run directory is missing, unreadable, malformed or of another format
    /// version.
    #[error(transparent)]
    Format(#[from] run_format::FormatError),
    /// The recording holds nothing the IA sent.
    #[error("{path}: no frame from the IA (address 0x00) to replay")]
    NothingToPlay {
        /// The frames file.
        path: PathBuf,
    },
}

/// The decoded frames of a run directory (`frames.jsonl`, up to its last whole line).
pub fn frames_of(dir: &Path) -> Result<Vec<TraceFrame>, ReplayError> {
    Ok(run_format::jsonl::read(&dir.join(run_format::FRAMES))?.rows)
}

/// The clock of a run directory's figures, from its `report.json`.
pub fn clock_of(dir: &Path) -> Result<Clock, ReplayError> {
    Ok(run_format::dir::read_report(dir)?.clock.clock())
}

impl Script {
    /// The IA's frames of the run in `dir`: every valid frame from address 0x00 in
    /// `frames.jsonl`, with the bus bytes of `trace.jsonl` inside its span. A recording on the
    /// host clock starts when the capture started, not at the boards' boot: its frames are
    /// shifted so the first goes out `host_start_ns` into the new run.
    pub fn from_run_dir(dir: &Path, host_start_ns: u64) -> Result<Script, ReplayError> {
        let frames = frames_of(dir)?;
        let bytes: Vec<TraceByte> = run_format::jsonl::read(&dir.join(run_format::TRACE))?.rows;
        let bus: Vec<&TraceByte> = bytes
            .iter()
            .filter(|b| b.wire == run_format::wire::BUS)
            .collect();
        let clock = clock_of(dir)?;
        let mut out: Vec<ScriptFrame> = Vec::new();
        let mut last_end_ns = 0;
        for f in &frames {
            if f.error || f.src != Some(Address::IA.raw()) {
                if let Some(prev) = out.last_mut() {
                    prev.answered = true;
                }
                last_end_ns = f.end_ns;
                continue;
            }
            let bytes: Vec<u8> = bus
                .iter()
                .filter(|b| b.start_ns >= f.start_ns && b.end_ns <= f.end_ns)
                .filter(|b| b.node == f.node)
                .map(|b| b.byte)
                .collect();
            let at_ns = f.start_ns;
            if !bytes.is_empty() {
                out.push(ScriptFrame {
                    at_ns,
                    bytes,
                    answered: false,
                    gap_ns: at_ns.saturating_sub(last_end_ns),
                });
            }
            last_end_ns = f.end_ns;
        }
        if out.is_empty() {
            return Err(ReplayError::NothingToPlay {
                path: dir.join("frames.jsonl"),
            });
        }
        if clock == Clock::Host {
            let first = out[0].at_ns;
            for f in &mut out {
                f.at_ns = f.at_ns - first + host_start_ns;
            }
        }
        Ok(Script {
            frames: out,
            clock,
            answer_wait_ns: DEFAULT_ANSWER_WAIT_NS,
        })
    }

    /// When the last frame goes out in the recording, ns.
    pub fn last_ns(&self) -> u64 {
        self.frames.last().map_or(0, |f| f.at_ns)
    }
}

/// How long the replay node listens after its last frame before the run may end, ns.
const LISTEN_AFTER_NS: u64 = 20_000_000;

/// See [`Script::answer_wait_ns`]: the protocol's answer window.
const DEFAULT_ANSWER_WAIT_NS: u64 = 1_000_000;

/// The node playing a [`Script`] in place of the emulated IA.
///
/// It keeps the recording's pace, and the protocol: a question the boards answered in the
/// recording waits for this run's answer, then for the recorded silence after it, before the
/// next goes out; a slower board delays the rest of the script instead of being talked over.
pub struct ReplayIa {
    frames: VecDeque<ScriptFrame>,
    last_ns: u64,
    answer_wait_ns: u64,
    record: Arc<Mutex<IaRecord>>,
    /// How much later than recorded the script runs, ns.
    delay_ns: u64,
    /// The previous frame: recorded time, whether it was answered then, when it went out.
    prev: Option<(u64, bool, u64)>,
    /// End of the last byte heard since the previous frame went out.
    heard_end_ns: Option<u64>,
}

impl ReplayIa {
    /// Plays `script`, keeping the run's time zero and end in `record` (time zero is the
    /// run's start: the recording's times are kept).
    pub fn new(script: &Script, record: Arc<Mutex<IaRecord>>) -> Self {
        record.lock().unwrap_or_else(|e| e.into_inner()).t0_ns = Some(0);
        ReplayIa {
            frames: script.frames.iter().cloned().collect(),
            last_ns: script.last_ns(),
            answer_wait_ns: script.answer_wait_ns,
            record,
            delay_ns: 0,
            prev: None,
            heard_end_ns: None,
        }
    }

    /// When the next frame may go out.
    fn due_ns(&self, f: &ScriptFrame) -> u64 {
        let paced = f.at_ns + self.delay_ns;
        let after = match (self.prev, self.heard_end_ns) {
            // The answer came: the recorded silence after it.
            (Some(_), Some(end)) => end + f.gap_ns,
            // The recording had an answer that has not come yet: wait for it, up to a window.
            (Some((at, true, sent)), None) => sent + (f.at_ns - at) + self.answer_wait_ns,
            _ => 0,
        };
        paced.max(after)
    }
}

impl Responder for ReplayIa {
    fn on_byte(&mut self, rx: RxChar, _now_ns: u64) {
        self.heard_end_ns = Some(rx.end_ns);
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        if let Some(f) = self.frames.front() {
            // One frame per call: the next waits for what this one brings.
            if self.due_ns(f) <= now_ns {
                let f = self.frames.pop_front().expect("checked");
                self.delay_ns = now_ns.saturating_sub(f.at_ns);
                self.prev = Some((f.at_ns, f.answered, now_ns));
                self.heard_end_ns = None;
                let mut r = self.record.lock().unwrap_or_else(|e| e.into_inner());
                // The orders among them are the run's stimuli (the spec's arrivals count from
                // them).
                if let Ok(frame) = bus_protocol::Frame::decode(&f.bytes) {
                    match frame.message {
                        Message::Poll(_) => r.polls.push((frame.dst.raw(), now_ns)),
                        _ => r.stimuli_sent_ns.push(now_ns),
                    }
                }
                out.extend_from_slice(&f.bytes);
            }
        }
        if self.frames.is_empty() && now_ns >= self.last_ns + self.delay_ns + LISTEN_AFTER_NS {
            self.record
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .finished = true;
        }
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        match self.frames.front() {
            Some(f) => Some(self.due_ns(f)),
            None => {
                let finished = self
                    .record
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .finished;
                (!finished).then_some(self.last_ns + self.delay_ns + LISTEN_AFTER_NS)
            }
        }
    }
}

/// One question of the IA and what answered it, in one trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Exchange {
    /// The question, as the golden trace prints it (`0x00->0x01 Poll budget=8`).
    pub question: String,
    /// When it went out, ns.
    pub at_ns: u64,
    /// The frames that followed it before the IA spoke again.
    pub answers: Vec<String>,
    /// Its answer's latency on the wire, ns, as the run paired them (`latency_ns` of
    /// `frames.jsonl`: `run_format::exchange`, the one pairing).
    pub latency_ns: Option<u64>,
}

fn text(f: &TraceFrame) -> String {
    match (f.src, f.dst) {
        (Some(s), Some(d)) => format!("{s:#04x}->{d:#04x} {}", f.text),
        _ => format!("ERROR {}", f.text),
    }
}

/// The IA's questions in `frames`, each with its answers.
pub fn exchanges(frames: &[TraceFrame]) -> Vec<Exchange> {
    let mut out: Vec<Exchange> = Vec::new();
    for f in frames {
        if !f.error && f.src == Some(Address::IA.raw()) {
            out.push(Exchange {
                question: text(f),
                at_ns: f.start_ns,
                answers: Vec::new(),
                latency_ns: None,
            });
        } else if let Some(x) = out.last_mut() {
            x.latency_ns = x.latency_ns.or(f.latency_ns);
            x.answers.push(text(f));
        }
    }
    out
}

/// A question whose answers differ between the recording and the replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// Index of the question (0 = the IA's first frame).
    pub index: usize,
    /// The question.
    pub question: String,
    /// What answered it in the recording.
    pub recorded: Vec<String>,
    /// What answered it in the replay.
    pub replayed: Vec<String>,
}

/// The comparison of a replay with its recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The recording's clock and the replay's.
    pub recorded_clock: Clock,
    /// See `recorded_clock`.
    pub replayed_clock: Clock,
    /// Questions in the recording, and in the replay.
    pub recorded_questions: usize,
    /// See `recorded_questions`.
    pub replayed_questions: usize,
    /// Questions answered alike (same frames, same content).
    pub same: usize,
    /// Questions answered differently, or asked in one trace only.
    pub differences: Vec<Difference>,
    /// For the questions answered alike: replayed minus recorded latency, ns (each on its
    /// own clock): the largest in magnitude, and where.
    pub max_latency_change_ns: Option<i64>,
    /// See `max_latency_change_ns`.
    pub max_latency_change_at: Option<usize>,
    /// Every latency pair of the questions answered alike: (index, recorded ns, replayed ns).
    pub latencies: Vec<(usize, u64, u64)>,
}

impl Comparison {
    /// Whether the boards answered every question as recorded.
    pub fn same_answers(&self) -> bool {
        self.differences.is_empty()
    }

    /// Sentences for the terminal.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "replay: {} of {} questions answered as recorded; {} differ\n",
            self.same,
            self.recorded_questions.max(self.replayed_questions),
            self.differences.len()
        );
        for d in self.differences.iter().take(10) {
            s.push_str(&format!(
                "  question {} ({}): recorded [{}], replayed [{}]\n",
                d.index,
                d.question,
                d.recorded.join("; "),
                d.replayed.join("; ")
            ));
        }
        if self.differences.len() > 10 {
            s.push_str(&format!(
                "  ... and {} more (replay.json)\n",
                self.differences.len() - 10
            ));
        }
        if let (Some(d), Some(i)) = (self.max_latency_change_ns, self.max_latency_change_at) {
            s.push_str(&format!(
                "latency: largest change {:+.3} µs at question {i} (recorded on the {}, replayed on the {})\n",
                d as f64 / 1e3,
                self.recorded_clock,
                self.replayed_clock
            ));
        }
        s
    }
}

/// Compares the replayed frames with the recorded ones, question by question.
pub fn compare(
    recorded: &[TraceFrame],
    recorded_clock: Clock,
    replayed: &[TraceFrame],
    replayed_clock: Clock,
) -> Comparison {
    let a = exchanges(recorded);
    let b = exchanges(replayed);
    let mut c = Comparison {
        recorded_clock,
        replayed_clock,
        recorded_questions: a.len(),
        replayed_questions: b.len(),
        same: 0,
        differences: Vec::new(),
        max_latency_change_ns: None,
        max_latency_change_at: None,
        latencies: Vec::new(),
    };
    for i in 0..a.len().max(b.len()) {
        let (x, y) = (a.get(i), b.get(i));
        let alike = match (x, y) {
            (Some(x), Some(y)) => x.question == y.question && x.answers == y.answers,
            _ => false,
        };
        if !alike {
            let any = x.or(y).expect("one of them");
            c.differences.push(Difference {
                index: i,
                question: any.question.clone(),
                recorded: x.map(|x| x.answers.clone()).unwrap_or_default(),
                replayed: y.map(|y| y.answers.clone()).unwrap_or_default(),
            });
            continue;
        }
        c.same += 1;
        let (x, y) = (x.expect("alike"), y.expect("alike"));
        if let (Some(l0), Some(l1)) = (x.latency_ns, y.latency_ns) {
            c.latencies.push((i, l0, l1));
            let d = l1 as i64 - l0 as i64;
            if c.max_latency_change_ns.is_none_or(|m| d.abs() > m.abs()) {
                c.max_latency_change_ns = Some(d);
                c.max_latency_change_at = Some(i);
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(src: u8, dst: u8, text: &str, start_us: u64, end_us: u64) -> TraceFrame {
        TraceFrame {
            wire: "bus".into(),
            node: if src == 0 {
                "ia".into()
            } else {
                format!("mf{src}")
            },
            start_ns: start_us * 1000,
            end_ns: end_us * 1000,
            src: Some(src),
            dst: Some(dst),
            text: text.into(),
            error: false,
            bytes: Vec::new(),
            latency_ns: None,
        }
    }

    /// The frames as a run writes them: answers paired on the wire.
    fn paired<const N: usize>(mut frames: [TraceFrame; N]) -> [TraceFrame; N] {
        run_format::exchange::annotate(&mut frames, "ia");
        frames
    }

    #[test]
    fn exchanges_pair_each_question_with_what_followed_it() {
        let frames = paired([
            f(0, 1, "Poll budget=8", 0, 90),
            f(1, 0, "NothingToSend", 110, 190),
            f(0, 0xFF, "MatchEnd", 1000, 1080),
            f(0, 3, "Poll budget=8", 2000, 2090),
            f(3, 0, "PoseReport x=1", 2120, 2200),
            f(3, 0, "NothingToSend", 2200, 2280),
        ]);
        let x = exchanges(&frames);
        assert_eq!(x.len(), 3);
        assert_eq!(x[0].answers, ["0x01->0x00 NothingToSend"]);
        assert_eq!(x[0].latency_ns, Some(20_000));
        assert!(x[1].answers.is_empty() && x[1].latency_ns.is_none());
        assert_eq!(x[2].answers.len(), 2);
        assert_eq!(x[2].latency_ns, Some(30_000));
    }

    #[test]
    fn the_comparison_names_each_question_answered_otherwise_and_the_latency_change() {
        let rec = paired([
            f(0, 1, "Poll budget=8", 0, 90),
            f(1, 0, "NothingToSend", 110, 190),
            f(0, 3, "Poll budget=8", 1000, 1090),
            f(3, 0, "NothingToSend", 1110, 1190),
        ]);
        let same = compare(&rec, Clock::Virtual, &rec, Clock::Virtual);
        assert!(same.same_answers());
        assert_eq!((same.same, same.max_latency_change_ns), (2, Some(0)));
        // The replay: board 1 answers 15 µs later, board 3 does not answer.
        let rep = paired([
            f(0, 1, "Poll budget=8", 0, 90),
            f(1, 0, "NothingToSend", 125, 205),
            f(0, 3, "Poll budget=8", 1000, 1090),
        ]);
        let c = compare(&rec, Clock::Virtual, &rep, Clock::Host);
        assert!(!c.same_answers());
        assert_eq!(c.same, 1);
        assert_eq!(c.differences.len(), 1);
        assert_eq!(c.differences[0].index, 1);
        assert_eq!(c.differences[0].recorded, ["0x03->0x00 NothingToSend"]);
        assert!(c.differences[0].replayed.is_empty());
        assert_eq!(c.max_latency_change_ns, Some(15_000));
        assert_eq!(c.latencies, [(0, 20_000, 35_000)]);
        let text = c.summary();
        assert!(
            text.contains("1 of 2 questions answered as recorded; 1 differ"),
            "{text}"
        );
        assert!(text.contains("+15.000 µs at question 0 (recorded on the virtual clock, replayed on the host clock)"), "{text}");
    }

    #[test]
    fn a_question_asked_in_one_trace_only_is_a_difference() {
        let rec = [f(0, 1, "Poll budget=8", 0, 90)];
        let c = compare(&rec, Clock::Virtual, &[], Clock::Virtual);
        assert_eq!(c.differences.len(), 1);
        assert_eq!(c.replayed_questions, 0);
    }
}
