//! The emulated IA board: a scripted bus master.
//!
//! It starts with **discovery**, as the real IA does at power-up: it polls every board of its
//! list in turn, waiting up to [`DISCOVERY_ANSWER_TIMEOUT_NS`] for each answer, until each has
//! answered once (or the discovery time is up: the silent ones are reported absent). That
//! moment is the scenario's time zero: from then on it polls the boards in turn at a fixed
//! period, waits for each answer up to its timeout, and sends the scenario's orders at their
//! times, never while an exchange is open (only the IA speaks on its own initiative).
//!
//! Discovery also lets freshly booted QEMU boards warm up (their first answers can take a few
//! milliseconds while QEMU translates code it has not run yet) without a late answer colliding
//! with the next poll, so runs repeat frame for frame.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use bus_protocol::instructions::Poll;
use bus_protocol::{Address, Decoder, Frame};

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
    /// Answers received: (address, poll time, first answer frame end).
    pub answers: Vec<(u8, u64, u64)>,
    /// Polls after discovery that got no answer in time: (address, poll time).
    pub timeouts: Vec<(u8, u64)>,
    /// When each stimulus went on the wire.
    pub stimuli_sent_ns: Vec<u64>,
    /// Every poll and stimulus scheduled before the end has been sent and the last exchange
    /// is over: the scenario is complete.
    pub finished: bool,
}

enum State {
    Idle,
    /// A poll to `address` sent at `sent_ns`, answer expected before `deadline_ns`.
    Waiting {
        address: u8,
        sent_ns: u64,
        deadline_ns: u64,
    },
}

enum Phase {
    /// Boards that have not answered yet; discovery ends at `until_ns` at the latest.
    Discovery {
        pending: Vec<u8>,
        next: usize,
        until_ns: u64,
    },
    /// The scenario runs; times of the schedule count from `t0_ns`.
    Scenario { t0_ns: u64 },
}

/// The scripted master; a [`Responder`] for the bus hub.
pub struct EmulatedIa {
    poll: Vec<u8>,
    next_poll: usize,
    poll_period_ns: u64,
    answer_timeout_ns: u64,
    next_poll_ns: u64,
    /// Orders still to send: (time ns after t0, bytes), in time order.
    schedule: Vec<(u64, Vec<u8>)>,
    /// Nothing new is sent from this long after t0 on (the scenario's duration).
    duration_ns: u64,
    decoder: Decoder,
    state: State,
    phase: Phase,
    /// Everything is sent and the last exchange is over.
    finished: bool,
    /// A question is out and its answer window open (see [`EmulatedIa::exchange_open`]).
    open: Arc<AtomicBool>,
    record: Arc<Mutex<IaRecord>>,
}

impl EmulatedIa {
    /// An IA that discovers `poll` for up to `discovery_ns`, then for `duration_ns` polls them
    /// every `poll_period_ns` and sends `schedule` (time ns after discovery, bytes).
    pub fn new(
        poll: Vec<u8>,
        poll_period_ns: u64,
        answer_timeout_ns: u64,
        discovery_ns: u64,
        duration_ns: u64,
        mut schedule: Vec<(u64, Vec<u8>)>,
        record: Arc<Mutex<IaRecord>>,
    ) -> Self {
        schedule.sort_by_key(|(t, _)| *t);
        EmulatedIa {
            phase: Phase::Discovery {
                pending: poll.clone(),
                next: 0,
                until_ns: discovery_ns,
            },
            poll,
            next_poll: 0,
            poll_period_ns,
            answer_timeout_ns,
            next_poll_ns: 0,
            schedule,
            duration_ns,
            decoder: Decoder::new(),
            state: State::Idle,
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

    fn set_idle(&mut self) {
        self.state = State::Idle;
        self.open.store(false, Ordering::Relaxed);
    }

    fn record(&self) -> std::sync::MutexGuard<'_, IaRecord> {
        self.record.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn send_poll(&mut self, address: u8, now_ns: u64, timeout_ns: u64, out: &mut Vec<u8>) {
        let Ok(dst) = Address::new(address) else {
            return;
        };
        let frame = Frame::new(Address::IA, dst, Poll { budget: 1 });
        out.extend_from_slice(&frame.to_bytes().expect("a poll fits"));
        self.state = State::Waiting {
            address,
            sent_ns: now_ns,
            deadline_ns: now_ns + timeout_ns,
        };
        self.open.store(true, Ordering::Relaxed);
    }

    /// Discovery step; returns `true` while discovery goes on.
    fn discover(&mut self, now_ns: u64, out: &mut Vec<u8>) -> bool {
        let Phase::Discovery {
            pending,
            next,
            until_ns,
        } = &mut self.phase
        else {
            return false;
        };
        if pending.is_empty() || now_ns >= *until_ns {
            let absent = std::mem::take(pending);
            self.phase = Phase::Scenario { t0_ns: now_ns };
            self.next_poll_ns = now_ns;
            let mut r = self.record();
            r.t0_ns = Some(now_ns);
            r.absent = absent;
            return false;
        }
        *next %= pending.len();
        let address = pending[*next];
        *next += 1;
        self.send_poll(address, now_ns, DISCOVERY_ANSWER_TIMEOUT_NS, out);
        true
    }
}

impl Responder for EmulatedIa {
    fn on_byte(&mut self, rx: RxChar, _now_ns: u64) {
        let Some(result) = self.decoder.push(rx.byte) else {
            return;
        };
        let State::Waiting {
            address, sent_ns, ..
        } = self.state
        else {
            return;
        };
        // With a budget of 1, the polled board's first frame ends the exchange; a bad frame
        // ends it too (the trace records it) and the IA moves on at the next slot.
        let from_polled = matches!(&result, Ok(frame) if frame.src.raw() == address);
        if !(from_polled || result.is_err()) {
            return;
        }
        self.set_idle();
        match &mut self.phase {
            Phase::Discovery { pending, .. } => {
                if from_polled {
                    pending.retain(|&a| a != address);
                }
            }
            Phase::Scenario { .. } => self.record().answers.push((address, sent_ns, rx.end_ns)),
        }
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        if let State::Waiting {
            address,
            sent_ns,
            deadline_ns,
        } = self.state
        {
            if now_ns < deadline_ns {
                return;
            }
            match self.phase {
                Phase::Discovery { .. } => {
                    self.record().discovery_timeouts.push((address, sent_ns))
                }
                Phase::Scenario { .. } => self.record().timeouts.push((address, sent_ns)),
            }
            self.decoder.reset();
            self.set_idle();
        }
        if self.discover(now_ns, out) {
            return;
        }
        let Phase::Scenario { t0_ns } = self.phase else {
            return;
        };
        // Everything *scheduled* before the end is sent, however late the host runs, so the
        // frame sequence does not depend on host timing; nothing after it.
        let end = t0_ns + self.duration_ns;
        self.schedule.retain(|(at, _)| t0_ns + *at < end);
        let polls_done = self.poll.is_empty() || self.next_poll_ns >= end;
        if polls_done && self.schedule.is_empty() {
            self.finished = true;
            self.record().finished = true;
            return;
        }
        if let Some((at, _)) = self.schedule.first() {
            if t0_ns + *at <= now_ns {
                let (_, bytes) = self.schedule.remove(0);
                out.extend_from_slice(&bytes);
                self.record().stimuli_sent_ns.push(now_ns);
                return;
            }
        }
        if polls_done || now_ns < self.next_poll_ns {
            return;
        }
        let address = self.poll[self.next_poll];
        self.next_poll = (self.next_poll + 1) % self.poll.len();
        // Polls keep a fixed schedule (not drifting with answer times), so runs repeat.
        self.next_poll_ns += self.poll_period_ns / self.poll.len() as u64;
        self.record().polls.push((address, now_ns));
        let timeout = self.answer_timeout_ns;
        self.send_poll(address, now_ns, timeout, out);
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        if self.finished {
            return None;
        }
        let deadline = match self.state {
            State::Waiting { deadline_ns, .. } => Some(deadline_ns),
            State::Idle => None,
        };
        let (poll, order) = match self.phase {
            // Discovery polls as soon as the bus is free.
            Phase::Discovery { .. } => (deadline.is_none().then_some(0), None),
            Phase::Scenario { t0_ns } => {
                let end = t0_ns + self.duration_ns;
                let poll =
                    (!self.poll.is_empty() && self.next_poll_ns < end).then_some(self.next_poll_ns);
                let order = self
                    .schedule
                    .first()
                    .map(|(t, _)| t0_ns + *t)
                    .filter(|&t| t < end);
                // Once both are done, one more call (when idle) records `finished`.
                let finish = (poll.is_none() && order.is_none() && deadline.is_none()).then_some(0);
                (poll.or(finish), order)
            }
        };
        [poll, order, deadline].into_iter().flatten().min()
    }
}
