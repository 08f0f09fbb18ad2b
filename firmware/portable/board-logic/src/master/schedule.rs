//! The send path: answer windows, discovery, the poll cycles and the order queue. Only
//! [`Master::poll`] sends, and only when no exchange is open and the bus has been silent for
//! the inter-frame silence.

use bus_protocol::{Address, Frame, Poll};

use super::{
    Exchange, Master, MasterConfig, MasterEvent, MasterIo, Order, Phase, Presence, Question, Watch,
};

/// Start of the cycle after the one that started at `start_us`, on the cycle grid: one cycle
/// later, or, when `now_us` is already past that, the last grid point before `now_us`
/// (a cycle that overran starts the next one at once; wholly missed cycles are skipped).
pub(super) fn next_cycle_start(config: &MasterConfig, start_us: u64, now_us: u64) -> u64 {
    let cycle = u64::from(config.cycle_us.max(1));
    let k = (now_us.saturating_sub(start_us) / cycle).max(1);
    start_us.saturating_add(k.saturating_mul(cycle))
}

impl Master {
    /// Runs the master at `now_us`: discards a partial frame on a silent line, closes an
    /// exchange whose answer window is over (a timeout, or the end of an answer that stopped
    /// short), and, when the bus is free, sends the next frame: a queued order first, else a
    /// discovery poll, else the cycle's next poll. Call it often: at least at
    /// [`next_deadline_us`](Self::next_deadline_us), and after every received byte.
    pub fn poll(&mut self, now_us: u64, io: &mut impl MasterIo) {
        if let Phase::Discovery {
            until_us: until_us @ None,
            ..
        } = &mut self.phase
        {
            *until_us = Some(now_us.saturating_add(u64::from(self.config.discovery_us)));
        }
        self.check_idle(now_us, io);
        if let Some(x) = self.exchange {
            if now_us < self.exchange_end_us(&x) {
                return;
            }
            if x.frames > 0 {
                self.close_answered(now_us, io);
            } else {
                self.close_timeout(now_us, io);
            }
        }
        // Discovery ends as soon as every board has answered (or its time is up). Until
        // then it polls every watched address in turn, those found included (they keep
        // being polled while the others are looked for).
        let mut discover = None;
        if let Phase::Discovery { until_us, next } = self.phase {
            let pending = self.boards.iter().any(|b| b.presence == Presence::Unknown);
            match self.next_slot(next, |_| true) {
                Some(i) if pending && until_us.is_some_and(|u| now_us < u) => {
                    discover = Some((until_us, i))
                }
                _ => self.end_discovery(now_us, io),
            }
        }
        if now_us < self.bus_free_us {
            return;
        }
        if let Some(order) = self.orders.pop_front() {
            self.send_order(order, now_us, io);
            return;
        }
        if let Some((until_us, i)) = discover {
            self.phase = Phase::Discovery {
                until_us,
                next: i + 1,
            };
            self.send_poll(i, Question::Discovery, now_us, io);
            return;
        }
        self.cycle_step(now_us, io);
    }

    /// When [`poll`](Self::poll) has something to do next, if nothing is received before:
    /// an answer window's end, the end of the bus silence before a frame is due, the next
    /// cycle's start, a partial frame's idle timeout. `None`: nothing is due until a byte
    /// arrives or an order is queued. A time in the past means "now".
    pub fn next_deadline_us(&self) -> Option<u64> {
        // Only a partial frame needs the idle check.
        let partial = !self.line_quiet && !self.decoder.raw().buffered().is_empty();
        let idle = partial.then(|| {
            self.last_rx_us
                .saturating_add(self.config.idle_timeout_us())
        });
        let next = match &self.exchange {
            Some(x) => Some(self.exchange_end_us(x)),
            None => self.next_send_us(),
        };
        [idle, next].into_iter().flatten().min()
    }

    fn next_send_us(&self) -> Option<u64> {
        let free = self.bus_free_us;
        if !self.orders.is_empty() {
            return Some(free);
        }
        match self.phase {
            Phase::Discovery { .. } => Some(free),
            Phase::Cycles { start_us, .. } => {
                if self.cycle_pending() {
                    return Some(free);
                }
                let next = start_us.saturating_add(u64::from(self.config.cycle_us.max(1)));
                if self.stop_us.is_some_and(|stop| next >= stop) {
                    return None;
                }
                Some(next.max(free))
            }
            Phase::Stopped => None,
        }
    }

    /// When the open exchange ends if nothing more arrives: the answer window after the
    /// question (plus the first character's own time, as bytes are seen at their end), or,
    /// once the answer has started, the window after its last byte.
    fn exchange_end_us(&self, x: &Exchange) -> u64 {
        match x.first_rx_us {
            None => x.deadline_us.saturating_add(self.config.char_us()),
            Some(_) => self
                .last_rx_us
                .saturating_add(u64::from(self.config.answer_window_us)),
        }
    }

    /// `true` while the current cycle still has a poll (or its probe) to send.
    pub(super) fn cycle_pending(&self) -> bool {
        let Phase::Cycles {
            next, probe_done, ..
        } = self.phase
        else {
            return false;
        };
        self.next_member(next).is_some() || (!probe_done && self.probe_due().is_some())
    }

    /// The first slot at or after `from` polled every cycle.
    fn next_member(&self, from: usize) -> Option<usize> {
        (from..self.boards.len()).find(|&i| {
            let b = &self.boards[i];
            b.watch == Watch::Expected || b.presence != Presence::Unknown
        })
    }

    /// The never-seen scanned slot to probe in this cycle, if the cycle has a probe.
    fn probe_due(&self) -> Option<usize> {
        let every = u32::from(self.config.probe_every_cycles);
        if every == 0 || self.cycle_count % every != 0 {
            return None;
        }
        self.next_slot(self.probe_next, |b| {
            b.watch == Watch::Scan && b.presence == Presence::Unknown
        })
    }

    /// The first slot at or after `from`, wrapping around, that satisfies `pred`.
    fn next_slot(&self, from: usize, pred: impl Fn(&super::BoardInfo) -> bool) -> Option<usize> {
        let n = self.boards.len();
        (0..n)
            .map(|k| (from + k) % n)
            .find(|&i| pred(&self.boards[i]))
    }

    fn end_discovery(&mut self, now_us: u64, io: &mut impl MasterIo) {
        let mut present = 0u8;
        for b in self.boards.iter_mut() {
            match (b.watch, b.presence) {
                (_, Presence::Present) => present = present.saturating_add(1),
                (Watch::Expected, Presence::Unknown) => {
                    b.presence = Presence::Absent;
                    io.event(MasterEvent::Absent {
                        address: b.address,
                        at_us: now_us,
                        misses: b.misses,
                    });
                }
                _ => {}
            }
        }
        io.event(MasterEvent::DiscoveryDone {
            at_us: now_us,
            present,
        });
        self.start_cycle(now_us);
    }

    fn start_cycle(&mut self, start_us: u64) {
        if self.stop_us.is_some_and(|stop| start_us >= stop) {
            self.phase = Phase::Stopped;
            return;
        }
        self.phase = Phase::Cycles {
            start_us,
            next: 0,
            probe_done: false,
        };
        self.cycle_count = self.cycle_count.wrapping_add(1);
        self.stats.cycles = self.stats.cycles.wrapping_add(1);
    }

    /// The cycle's next poll, its probe, or the silence until the next cycle.
    fn cycle_step(&mut self, now_us: u64, io: &mut impl MasterIo) {
        // At most two turns: the end of one cycle, then the first poll of the next.
        for _ in 0..2 {
            let Phase::Cycles {
                start_us,
                next,
                probe_done,
            } = self.phase
            else {
                return;
            };
            if let Some(i) = self.next_member(next) {
                self.phase = Phase::Cycles {
                    start_us,
                    next: i + 1,
                    probe_done,
                };
                self.send_poll(i, Question::Poll, now_us, io);
                return;
            }
            if !probe_done {
                let probe = self.probe_due();
                self.phase = Phase::Cycles {
                    start_us,
                    next: self.boards.len(),
                    probe_done: true,
                };
                if let Some(i) = probe {
                    self.probe_next = i + 1;
                    self.send_poll(i, Question::Probe, now_us, io);
                    return;
                }
            }
            // The cycle's polls are done: silence until the next cycle.
            let start = next_cycle_start(&self.config, start_us, now_us);
            if now_us < start {
                return;
            }
            self.start_cycle(start);
        }
    }

    fn send_poll(&mut self, slot: usize, question: Question, now_us: u64, io: &mut impl MasterIo) {
        let Some(b) = self.boards.get_mut(slot) else {
            return;
        };
        let address = b.address;
        let frame = Frame::new(
            Address::IA,
            address,
            Poll {
                budget: self
                    .config
                    .budget
                    .clamp(1, bus_protocol::timing::MAX_POLL_BUDGET),
            },
        );
        let Ok(bytes) = frame.to_bytes() else {
            return;
        };
        b.polls = b.polls.wrapping_add(1);
        self.stats.polls = self.stats.polls.wrapping_add(1);
        io.send(&bytes);
        io.event(MasterEvent::Polled {
            address,
            question,
            at_us: now_us,
        });
        self.open(address, Some(slot), question, bytes.len(), now_us);
    }

    fn send_order(&mut self, order: Order, now_us: u64, io: &mut impl MasterIo) {
        self.stats.orders = self.stats.orders.wrapping_add(1);
        io.send(&order.bytes);
        io.event(MasterEvent::OrderSent {
            to: order.to,
            awaits_answer: order.answer_from.is_some(),
            at_us: now_us,
        });
        let len = order.bytes.len();
        match order.answer_from {
            Some(address) => {
                let slot = self.slot_of(address);
                self.open(address, slot, Question::Order, len, now_us);
            }
            None => {
                self.bus_free_us = now_us
                    .saturating_add(self.config.wire_us(len))
                    .saturating_add(self.config.silence_us());
            }
        }
    }

    fn open(
        &mut self,
        address: Address,
        slot: Option<usize>,
        question: Question,
        len: usize,
        now_us: u64,
    ) {
        let q_end_us = now_us.saturating_add(self.config.wire_us(len));
        let window = match question {
            Question::Discovery => self.config.discovery_window_us,
            _ => self.config.answer_window_us,
        };
        self.exchange = Some(Exchange {
            address,
            question,
            slot,
            sent_us: now_us,
            deadline_us: q_end_us.saturating_add(u64::from(window)),
            q_end_us,
            first_rx_us: None,
            frames: 0,
        });
        self.bus_free_us = q_end_us.saturating_add(self.config.silence_us());
    }
}
