//! The receive path: decode what the bus carries, match it to the open exchange, close
//! exchanges (answered or timed out) and keep each board's presence.

use bus_protocol::{Address, DecodeError, Frame, Message, MAX_FRAME, OVERHEAD};

use super::{Master, MasterEvent, MasterIo, Presence, Question};

impl Master {
    /// Feeds one byte received on the bus at `now_us` (when its last bit arrived, or as soon
    /// after as the RX interrupt saw it). Never sends: answers close exchanges, and
    /// [`poll`](Self::poll) sends what comes next.
    pub fn on_byte(&mut self, byte: u8, now_us: u64, io: &mut impl MasterIo) {
        self.last_rx_us = now_us;
        self.line_quiet = false;
        self.bus_free_us = self
            .bus_free_us
            .max(now_us.saturating_add(self.config.silence_us()));
        if let Some(x) = self.exchange.as_mut() {
            x.first_rx_us.get_or_insert(now_us);
        }
        let first = self.decoder.push(byte);
        self.drain(first, now_us, io);
    }

    /// Discards a partial frame once the line has been silent for the idle timeout.
    pub(super) fn check_idle(&mut self, now_us: u64, io: &mut impl MasterIo) {
        if self.line_quiet || now_us.saturating_sub(self.last_rx_us) < self.config.idle_timeout_us()
        {
            return;
        }
        self.line_quiet = true;
        let first = self.decoder.idle();
        self.drain(first, now_us, io);
    }

    fn drain(
        &mut self,
        first: Option<Result<Frame, DecodeError>>,
        now_us: u64,
        io: &mut impl MasterIo,
    ) {
        let mut event = first;
        // A rescan can reveal further frames; bounded (a frame needs at least 8 bytes and the
        // decoder buffers at most one frame's worth).
        for _ in 0..(MAX_FRAME / OVERHEAD + 1) {
            match event {
                None => return,
                Some(r) => self.on_frame(r, now_us, io),
            }
            event = self.decoder.poll();
        }
    }

    fn on_frame(
        &mut self,
        result: Result<Frame, DecodeError>,
        now_us: u64,
        io: &mut impl MasterIo,
    ) {
        let frame = match result {
            Ok(f) => f,
            Err(error) => {
                self.stats.bad_frames = self.stats.bad_frames.wrapping_add(1);
                io.event(MasterEvent::BadFrame {
                    error,
                    at_us: now_us,
                });
                return;
            }
        };
        if frame.src == Address::IA {
            // The master's own frame, heard back on a line with local echo.
            return;
        }
        let budget = self.budget();
        let Some(x) = self
            .exchange
            .as_mut()
            .filter(|x| x.address == frame.src && frame.dst == Address::IA)
        else {
            self.stats.stray_frames = self.stats.stray_frames.wrapping_add(1);
            io.event(MasterEvent::Stray {
                src: frame.src,
                dst: frame.dst,
                at_us: now_us,
            });
            return;
        };
        x.frames = x.frames.saturating_add(1);
        let nothing = matches!(frame.message, Message::NothingToSend(_));
        // An order's answer is one frame; a poll's ends with NothingToSend or the budget.
        let close = match x.question {
            Question::Order => true,
            _ => nothing || x.frames >= budget,
        };
        if !nothing {
            io.event(MasterEvent::Received {
                frame,
                at_us: now_us,
            });
        }
        if close {
            self.close_answered(now_us, io);
        }
    }

    pub(super) fn budget(&self) -> u8 {
        self.config
            .budget
            .clamp(1, bus_protocol::timing::MAX_POLL_BUDGET)
    }

    /// The exchange got its answer.
    pub(super) fn close_answered(&mut self, now_us: u64, io: &mut impl MasterIo) {
        let Some(x) = self.exchange.take() else {
            return;
        };
        let first = x.first_rx_us.unwrap_or(now_us);
        let start = first.saturating_sub(self.config.char_us());
        let latency = start.saturating_sub(x.q_end_us);
        self.stats.answers = self.stats.answers.wrapping_add(1);
        io.event(MasterEvent::Answered {
            address: x.address,
            question: x.question,
            sent_us: x.sent_us,
            latency_us: u32::try_from(latency).unwrap_or(u32::MAX),
            frames: x.frames,
        });
        let Some(b) = x.slot.and_then(|i| self.boards.get_mut(i)) else {
            return;
        };
        b.answers = b.answers.wrapping_add(1);
        b.misses = 0;
        let address = b.address;
        match b.presence {
            Presence::Present => {}
            Presence::Unknown => {
                b.presence = Presence::Present;
                io.event(MasterEvent::Found {
                    address,
                    at_us: now_us,
                });
            }
            Presence::Absent => {
                b.presence = Presence::Present;
                io.event(MasterEvent::Back {
                    address,
                    at_us: now_us,
                });
            }
        }
    }

    /// The exchange ended without a valid answer.
    pub(super) fn close_timeout(&mut self, now_us: u64, io: &mut impl MasterIo) {
        let Some(x) = self.exchange.take() else {
            return;
        };
        self.stats.timeouts = self.stats.timeouts.wrapping_add(1);
        let absent_after = self.config.absent_after.max(1);
        let slot = x.slot.and_then(|i| self.boards.get_mut(i));
        let misses = match slot {
            Some(b) => {
                b.timeouts = b.timeouts.wrapping_add(1);
                b.misses = b.misses.saturating_add(1);
                b.misses
            }
            None => 1,
        };
        io.event(MasterEvent::Timeout {
            address: x.address,
            question: x.question,
            sent_us: x.sent_us,
            misses,
        });
        if let Some(b) = x.slot.and_then(|i| self.boards.get_mut(i)) {
            if b.presence == Presence::Present && b.misses >= absent_after {
                b.presence = Presence::Absent;
                io.event(MasterEvent::Absent {
                    address: b.address,
                    at_us: now_us,
                    misses: b.misses,
                });
            }
        }
    }
}
