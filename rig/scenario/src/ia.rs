//! The emulated IA board: a scripted bus master. It polls the boards in turn at a fixed
//! period, waits for each answer up to a timeout, and sends the scenario's orders at their
//! times, never while an exchange is open (only the IA speaks on its own initiative).
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use bus_protocol::instructions::Poll;
use bus_protocol::{Address, Decoder, Frame};

/// What the emulated IA saw, shared with the runner.
#[derive(Debug, Default, Clone)]
pub struct IaRecord {
    /// Polls sent, per address.
    pub polls: Vec<(u8, u64)>,
    /// Answers received: (address, poll time ns, first answer byte end ns).
    pub answers: Vec<(u8, u64, u64)>,
    /// Polls that got no answer in time: (address, poll time ns).
    pub timeouts: Vec<(u8, u64)>,
    /// When each stimulus went on the wire, ns.
    pub stimuli_sent_ns: Vec<u64>,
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

/// The scripted master; a [`Responder`] for the bus hub.
pub struct EmulatedIa {
    poll: Vec<u8>,
    next_poll: usize,
    poll_period_ns: u64,
    answer_timeout_ns: u64,
    next_poll_ns: u64,
    /// Orders still to send: (time ns, encoded frame), in time order.
    schedule: Vec<(u64, Vec<u8>)>,
    decoder: Decoder,
    state: State,
    record: Arc<Mutex<IaRecord>>,
}

impl EmulatedIa {
    /// An IA polling `poll` every `poll_period_ns`, sending `schedule` (time ns, frame).
    pub fn new(
        poll: Vec<u8>,
        poll_period_ns: u64,
        answer_timeout_ns: u64,
        mut schedule: Vec<(u64, Frame)>,
        record: Arc<Mutex<IaRecord>>,
    ) -> Self {
        schedule.sort_by_key(|(t, _)| *t);
        let schedule = schedule
            .into_iter()
            .map(|(t, f)| (t, f.to_bytes().expect("scenario frames fit").to_vec()))
            .collect();
        EmulatedIa {
            poll,
            next_poll: 0,
            poll_period_ns,
            answer_timeout_ns,
            next_poll_ns: 0,
            schedule,
            decoder: Decoder::new(),
            state: State::Idle,
            record,
        }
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
        let done = match &result {
            Ok(frame) => frame.src.raw() == address,
            Err(_) => true,
        };
        if done {
            self.record
                .lock()
                .expect("record lock")
                .answers
                .push((address, sent_ns, rx.end_ns));
            self.state = State::Idle;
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
            self.record
                .lock()
                .expect("record lock")
                .timeouts
                .push((address, sent_ns));
            self.decoder.reset();
            self.state = State::Idle;
        }
        if let Some((at, _)) = self.schedule.first() {
            if *at <= now_ns {
                let (_, bytes) = self.schedule.remove(0);
                out.extend_from_slice(&bytes);
                self.record
                    .lock()
                    .expect("record lock")
                    .stimuli_sent_ns
                    .push(now_ns);
                return;
            }
        }
        if self.poll.is_empty() || now_ns < self.next_poll_ns {
            return;
        }
        let address = self.poll[self.next_poll];
        self.next_poll = (self.next_poll + 1) % self.poll.len();
        // Polls keep a fixed schedule (not drifting with answer times), so runs repeat.
        self.next_poll_ns += self.poll_period_ns / self.poll.len() as u64;
        let Ok(dst) = Address::new(address) else {
            return;
        };
        let frame = Frame::new(Address::IA, dst, Poll { budget: 1 });
        out.extend_from_slice(&frame.to_bytes().expect("a poll fits"));
        self.record
            .lock()
            .expect("record lock")
            .polls
            .push((address, now_ns));
        self.state = State::Waiting {
            address,
            sent_ns: now_ns,
            deadline_ns: now_ns + self.answer_timeout_ns,
        };
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        let poll = (!self.poll.is_empty()).then_some(self.next_poll_ns);
        let order = self.schedule.first().map(|(t, _)| *t);
        let deadline = match self.state {
            State::Waiting { deadline_ns, .. } => Some(deadline_ns),
            State::Idle => None,
        };
        [poll, order, deadline].into_iter().flatten().min()
    }
}
