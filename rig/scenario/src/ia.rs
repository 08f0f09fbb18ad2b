//! The emulated IA board: the firmware's own bus master (`board_logic::master::Master`) on
//! the rig's bus, with the scenario's schedule of orders.
//!
//! Polling, answer windows, discovery, retries and presence are the master's (the same code
//! the IA firmware runs; see `board_logic`'s documentation for the rules). This wrapper only
//! adds what a scenario needs around it:
//! - the master expects the boards of the spec's `poll` list; **discovery** polls them in
//!   turn, waiting up to [`DISCOVERY_ANSWER_TIMEOUT_NS`] for each answer, until each has
//!   answered once (or `discovery_ms` is up: the silent ones are reported absent). That
//!   moment is the scenario's time zero;
//! - from then on the master polls every board once per cycle (`poll_period_ms`), in turn,
//!   then leaves the bus silent until the next cycle; the wrapper hands it the stimuli at
//!   their times, and the master sends them between two exchanges, after the silence;
//! - nothing new starts after the scenario's duration: once the last cycle and stimulus
//!   are over the record says `finished`;
//! - what happened goes to an [`IaRecord`] the runner reads; [`EmulatedIa::exchange_open`]
//!   tells the lockstep runner when a board may be answering.
//!
//! The master counts in µs: the wrapper gives it each byte's wire end rounded up to the µs
//! and wakes it on whole µs, so every wire time stays exact and runs repeat byte for byte.
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use board_logic::master::{Master, MasterConfig, MasterEvent, MasterIo, Question, Watch};
use bus_hub::{Responder, RxChar};
use bus_protocol::Address;

/// How long a discovery poll waits for its answer.
pub const DISCOVERY_ANSWER_TIMEOUT_NS: u64 = 50_000_000;

/// What the emulated IA saw, shared with the runner. Times are ns of run time.
#[derive(Debug, Default, Clone)]
pub struct IaRecord {
    /// When discovery ended: the scenario's time zero.
    pub t0_ns: Option<u64>,
    /// Boards that never answered during discovery.
    pub absent: Vec<u8>,
    /// Discovery polls that got no answer: (address, poll time).
    pub discovery_timeouts: Vec<(u8, u64)>,
    /// Polls sent after discovery: (address, time).
    pub polls: Vec<(u8, u64)>,
    /// Answers to those polls: (address, poll time, time the answer was complete).
    pub answers: Vec<(u8, u64, u64)>,
    /// Polls and orders after discovery that got no valid answer in time: (address, time
    /// sent).
    pub timeouts: Vec<(u8, u64)>,
    /// Boards the master reported absent after discovery (missed answers in a row):
    /// (address, time).
    pub went_absent: Vec<(u8, u64)>,
    /// Absent boards that answered again: (address, time).
    pub back: Vec<(u8, u64)>,
    /// When each stimulus went on the wire.
    pub stimuli_sent_ns: Vec<u64>,
    /// Broken frames the master heard.
    pub bad_frames: usize,
    /// Valid frames nobody asked for.
    pub stray_frames: usize,
    /// Every poll and stimulus scheduled before the end has been sent and the last exchange
    /// is over: the scenario is complete.
    pub finished: bool,
}

/// The master's line and event sink for one call: bytes to drive now, events to record.
#[derive(Default)]
struct Io {
    out: Vec<u8>,
    events: Vec<MasterEvent>,
}

impl MasterIo for Io {
    fn send(&mut self, bytes: &[u8]) {
        self.out.extend_from_slice(bytes);
    }
    fn event(&mut self, event: MasterEvent) {
        self.events.push(event);
    }
}

/// The emulated IA; a [`Responder`] for the bus hub.
pub struct EmulatedIa {
    master: Master,
    /// Orders still to hand to the master: (time ns after t0, bytes), in time order.
    schedule: VecDeque<(u64, Vec<u8>)>,
    /// Nothing new is sent from this long after t0 on (the scenario's duration).
    duration_ns: u64,
    t0_ns: Option<u64>,
    /// The time of the call in progress, µs.
    now_us: u64,
    /// Everything is sent and the last exchange is over.
    finished: bool,
    /// A question is out and its answer window open (see [`EmulatedIa::exchange_open`]).
    open: Arc<AtomicBool>,
    record: Arc<Mutex<IaRecord>>,
}

/// Whole µs of a ns time, rounded up (a byte is seen no earlier than its end).
fn us_up(ns: u64) -> u64 {
    ns.div_ceil(1000)
}

impl EmulatedIa {
    /// The master configuration of a spec's emulated IA: the protocol's timing on `line`,
    /// with the spec's cycle, answer window and discovery time, and the rig's 50 ms
    /// discovery window (QEMU boards answer their first poll once booted).
    pub fn config(
        line: bus_protocol::LineConfig,
        poll_period_ns: u64,
        answer_timeout_ns: u64,
        discovery_ns: u64,
        budget: u8,
    ) -> MasterConfig {
        let us = |ns: u64| u32::try_from(us_up(ns)).unwrap_or(u32::MAX);
        MasterConfig {
            line,
            answer_window_us: us(answer_timeout_ns),
            cycle_us: us(poll_period_ns).max(1),
            budget,
            // Never shorter than the answer window (a bench's adapters widen it).
            discovery_window_us: us(DISCOVERY_ANSWER_TIMEOUT_NS.max(answer_timeout_ns)),
            discovery_us: us(discovery_ns),
            // The spec lists the boards: nothing else to look for.
            probe_every_cycles: 0,
            ..MasterConfig::DEFAULT
        }
    }

    /// An IA running `config` that expects the boards of `poll` (polled in that order),
    /// and for `duration_ns` after discovery sends `schedule` (time ns after discovery,
    /// bytes). Addresses that are not boards are ignored.
    pub fn new(
        config: MasterConfig,
        poll: &[u8],
        duration_ns: u64,
        mut schedule: Vec<(u64, Vec<u8>)>,
        record: Arc<Mutex<IaRecord>>,
    ) -> Self {
        schedule.sort_by_key(|(t, _)| *t);
        let mut master = Master::new(config);
        for &a in poll {
            if let Ok(address) = Address::new(a) {
                let _ = master.watch(address, Watch::Expected);
            }
        }
        EmulatedIa {
            master,
            schedule: schedule.into(),
            duration_ns,
            t0_ns: None,
            now_us: 0,
            finished: false,
            open: Arc::default(),
            record,
        }
    }

    /// A flag that is set while a question is out and its answer window open: the only time
    /// a slave may drive the bus. The scenario runner uses it to take long steps while the
    /// bus is silent.
    pub fn exchange_open(&self) -> Arc<AtomicBool> {
        self.open.clone()
    }

    fn record(&self) -> std::sync::MutexGuard<'_, IaRecord> {
        self.record.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Records what the master reported, and starts the scenario at the end of discovery.
    fn absorb(&mut self, events: Vec<MasterEvent>) {
        self.open
            .store(self.master.exchange_open(), Ordering::Relaxed);
        for event in events {
            let ns = |us: u64| us * 1000;
            let started = self.t0_ns.is_some();
            let mut r = self.record();
            match event {
                MasterEvent::DiscoveryDone { at_us, .. } => {
                    r.t0_ns = Some(ns(at_us));
                    drop(r);
                    self.t0_ns = Some(ns(at_us));
                    self.master
                        .stop_cycles_at(at_us + self.duration_ns.div_ceil(1000));
                }
                MasterEvent::Polled {
                    address,
                    question: Question::Poll | Question::Probe,
                    at_us,
                } => r.polls.push((address.raw(), ns(at_us))),
                MasterEvent::Answered {
                    address,
                    question: Question::Poll | Question::Probe,
                    sent_us,
                    ..
                } => r
                    .answers
                    .push((address.raw(), ns(sent_us), ns(self.now_us.max(sent_us)))),
                MasterEvent::Timeout {
                    address,
                    question,
                    sent_us,
                    ..
                } => match question {
                    Question::Discovery => r.discovery_timeouts.push((address.raw(), ns(sent_us))),
                    _ => r.timeouts.push((address.raw(), ns(sent_us))),
                },
                MasterEvent::Absent { address, at_us, .. } => {
                    if started {
                        r.went_absent.push((address.raw(), ns(at_us)));
                    } else {
                        r.absent.push(address.raw());
                    }
                }
                MasterEvent::Back { address, at_us } => r.back.push((address.raw(), ns(at_us))),
                MasterEvent::OrderSent { at_us, .. } => r.stimuli_sent_ns.push(ns(at_us)),
                MasterEvent::BadFrame { .. } => r.bad_frames += 1,
                MasterEvent::Stray { .. } => r.stray_frames += 1,
                _ => {}
            }
        }
    }
}

impl Responder for EmulatedIa {
    fn on_byte(&mut self, rx: RxChar, _now_ns: u64) {
        let mut io = Io::default();
        let t = us_up(rx.end_ns);
        self.now_us = t;
        self.master.on_byte(rx.byte, t, &mut io);
        self.absorb(io.events);
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        let now_us = now_ns / 1000;
        self.now_us = now_us;
        if let Some(t0) = self.t0_ns {
            // Everything *scheduled* before the end is sent, however late; nothing after it.
            let end = t0 + self.duration_ns;
            self.schedule.retain(|(at, _)| t0 + *at < end);
            while self
                .schedule
                .front()
                .is_some_and(|(at, _)| t0 + *at <= now_ns)
            {
                let (_, bytes) = self.schedule.pop_front().expect("checked");
                if self.master.push_raw(&bytes).is_err() {
                    tracing::warn!("emulated IA: order queue full, a stimulus is dropped");
                }
            }
        }
        let mut io = Io::default();
        self.master.poll(now_us, &mut io);
        out.extend_from_slice(&io.out);
        self.absorb(io.events);
        if self.t0_ns.is_some() && self.schedule.is_empty() && self.master.is_done(now_us) {
            self.finished = true;
            self.record().finished = true;
        }
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        if self.finished {
            return None;
        }
        let master = self.master.next_deadline_us().map(|us| us * 1000);
        let order = self
            .t0_ns
            .and_then(|t0| self.schedule.front().map(|(at, _)| t0 + at));
        // Once nothing is due, one more call records `finished`.
        let finish = (master.is_none() && order.is_none()).then_some(0);
        [master, order, finish].into_iter().flatten().min()
    }
}
