//! The bus slave: decode, filter, answer; orders update the PWM ramps and AX-12 jobs. This is
//! the RS485 RX path: no AX-12 or PWM I/O here.

use bus_protocol::{
    Ack, Address, DecodeError, Frame, Instruction, LocalServo, Message, MoveServos, Nack, NackCode,
    NodeKind, NothingToSend, MAX_FRAME,
};

use super::ax12::SlotState;
use super::{
    Answer, BusOutput, MfBoard, Report, AX12_FIRST_ID, AX12_VALUE_MAX, NOTHING_TO_SEND_LEN,
};

impl MfBoard {
    /// Feeds one byte received on the RS485 bus at `now_us`. Returns the answer to send at
    /// once, if this byte completed a question to this board.
    pub fn on_bus_byte(&mut self, byte: u8, now_us: u64) -> BusOutput {
        let mut out = BusOutput::default();
        self.last_rx_us = now_us;
        self.line_quiet = false;
        let first = self.decoder.push(byte);
        self.drain_decoder(first, now_us, &mut out);
        out
    }

    /// Discards a partial frame once the bus has been silent for
    /// [`MfConfig::bus_idle_timeout_us`](super::MfConfig::bus_idle_timeout_us) since the last
    /// byte (as [`on_bus_idle`](Self::on_bus_idle)). For the periodic path: calling it early or often is harmless, and it acts once per
    /// silence.
    pub fn check_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let silent = now_us.saturating_sub(self.last_rx_us);
        if self.line_quiet || silent < u64::from(self.config.bus_idle_timeout_us) {
            return BusOutput::default();
        }
        self.line_quiet = true;
        self.on_bus_idle(now_us)
    }

    /// The bus went idle (no byte for the idle timeout): a partial frame is discarded.
    pub fn on_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let mut out = BusOutput::default();
        let first = self.decoder.idle();
        self.drain_decoder(first, now_us, &mut out);
        out
    }

    fn drain_decoder(
        &mut self,
        first: Option<Result<Frame, DecodeError>>,
        now_us: u64,
        out: &mut BusOutput,
    ) {
        let mut event = first;
        // A rescan can reveal further frames; bounded (a frame needs at least 8 bytes and
        // the decoder buffers at most one frame's worth).
        for _ in 0..(MAX_FRAME / NOTHING_TO_SEND_LEN + 1) {
            match event {
                None => return,
                Some(r) => self.on_event(r, now_us, out),
            }
            event = self.decoder.poll();
        }
    }

    fn on_event(&mut self, event: Result<Frame, DecodeError>, now_us: u64, out: &mut BusOutput) {
        let frame = match event {
            Ok(f) => f,
            Err(e) => {
                let s = &mut self.stats;
                let counter = match e {
                    DecodeError::BadCrc { .. } => &mut s.bad_crc,
                    DecodeError::TooLong { .. } => &mut s.too_long,
                    DecodeError::Truncated { .. } => &mut s.truncated,
                    DecodeError::UnsupportedVersion { .. } => &mut s.unsupported_version,
                    DecodeError::InvalidAddress { .. } => &mut s.invalid_address,
                    DecodeError::UnknownInstruction { .. } => &mut s.unknown_instruction,
                    _ => &mut s.malformed,
                };
                *counter = counter.wrapping_add(1);
                return;
            }
        };
        self.stats.frames_ok = self.stats.frames_ok.wrapping_add(1);
        if !frame.dst.reaches(self.address) || frame.src != Address::IA {
            self.stats.frames_ignored = self.stats.frames_ignored.wrapping_add(1);
            return;
        }
        self.stats.frames_for_me = self.stats.frames_for_me.wrapping_add(1);
        let unicast = !frame.dst.is_broadcast();
        if unicast {
            out.question_end = true;
        }
        let reply: Option<Message> = match &frame.message {
            Message::Poll(p) if unicast => {
                let answer = self.poll_answer(p.budget);
                self.stats.polls_answered = self.stats.polls_answered.wrapping_add(1);
                out.answer = Some(answer);
                None
            }
            Message::MoveServos(m) => {
                let problem = self.apply_move(m, now_us);
                let code = Instruction::MoveServos.code();
                match (unicast, problem) {
                    (true, None) => Some(Ack { instruction: code }.into()),
                    (true, Some(error)) => Some(
                        Nack {
                            instruction: code,
                            error,
                        }
                        .into(),
                    ),
                    (false, Some(error)) => {
                        self.queue(Report::Nack(Nack {
                            instruction: code,
                            error,
                        }));
                        None
                    }
                    (false, None) => None,
                }
            }
            other if other_is_motion(other) && (unicast || matches!(other, Message::Stop(_))) => {
                match self.motion_order(other, now_us) {
                    Some(result) if unicast => {
                        let instruction = other.instruction().code();
                        Some(match result {
                            Ok(()) => Ack { instruction }.into(),
                            Err(error) => Nack { instruction, error }.into(),
                        })
                    }
                    _ => None,
                }
            }
            other => {
                // An order for MF boards that this state machine does not implement: refuse it
                // when addressed to us (broadcasts are never answered).
                let i = other.instruction();
                if unicast
                    && i.senders().contains(NodeKind::Ia)
                    && i.addressees().contains(NodeKind::MultiFunction)
                {
                    Some(
                        Nack {
                            instruction: other.instruction().code(),
                            error: NackCode::NotSupported,
                        }
                        .into(),
                    )
                } else {
                    None
                }
            }
        };
        if let Some(msg) = reply {
            let mut answer = Answer::new();
            if push_frame(&mut answer, self.address, &msg) {
                self.stats.orders_answered = self.stats.orders_answered.wrapping_add(1);
                out.answer = Some(answer);
            }
        }
    }

    /// Builds the answer to a `Poll`: up to `budget` queued reports (oldest first), then
    /// `NothingToSend` if the queue emptied before the budget was used.
    fn poll_answer(&mut self, budget: u8) -> Answer {
        let budget = budget.clamp(1, bus_protocol::timing::MAX_POLL_BUDGET);
        let mut answer = Answer::new();
        let mut sent = 0u8;
        while sent < budget {
            let Some(report) = self.reports.front().copied() else {
                break;
            };
            let mut buf = [0u8; MAX_FRAME];
            let Ok(n) = Frame::new(self.address, Address::IA, report.message()).encode(&mut buf)
            else {
                // Cannot happen (reports are small); never block the queue on it.
                self.reports.pop_front();
                self.stats.reports_dropped = self.stats.reports_dropped.wrapping_add(1);
                continue;
            };
            // Keep room for the closing NothingToSend.
            if answer.len() + n + NOTHING_TO_SEND_LEN > MAX_FRAME {
                break;
            }
            let _ = answer.extend_from_slice(buf.get(..n).unwrap_or(&[]));
            self.reports.pop_front();
            sent += 1;
        }
        if sent < budget && self.reports.is_empty() {
            push_frame(&mut answer, self.address, &NothingToSend {}.into());
        }
        answer
    }

    pub(super) fn queue(&mut self, report: Report) {
        if self.reports.push_back(report).is_err() {
            self.stats.reports_dropped = self.stats.reports_dropped.wrapping_add(1);
        }
    }

    /// Takes the entries of `m` for this board; returns the reason to refuse part of it.
    fn apply_move(&mut self, m: &MoveServos, now_us: u64) -> Option<NackCode> {
        let mut problem: Option<NackCode> = None;
        let mut any = false;
        let duration_us = m.time_ms as u64 * 1000;
        for s in m.for_board(self.address) {
            any = true;
            let local = s.id.local();
            if !self.config.is_fitted(local.local_id()) {
                problem = Some(NackCode::InvalidServo);
                continue;
            }
            match local {
                LocalServo::Pwm(ch) => {
                    let Some(c) = self.pwm.get_mut(ch as usize) else {
                        problem = Some(NackCode::InvalidServo);
                        continue;
                    };
                    if !(self.config.pwm_min..=self.config.pwm_max).contains(&s.destination) {
                        problem.get_or_insert(NackCode::OutOfRange);
                        continue;
                    }
                    c.from = c.at(now_us);
                    c.to = s.destination;
                    c.t0_us = now_us;
                    c.t1_us = now_us.saturating_add(duration_us);
                    c.driven = true;
                }
                LocalServo::Ax12(id) => {
                    let Some(slot) = self
                        .ax12
                        .get_mut((id as usize).wrapping_sub(AX12_FIRST_ID as usize))
                    else {
                        problem = Some(NackCode::InvalidServo);
                        continue;
                    };
                    if s.destination > AX12_VALUE_MAX || s.max_torque > AX12_VALUE_MAX {
                        problem.get_or_insert(NackCode::OutOfRange);
                        continue;
                    }
                    slot.goal = s.destination;
                    slot.torque = s.max_torque;
                    slot.deadline_us = now_us.saturating_add(duration_us);
                    slot.generation = slot.generation.wrapping_add(1);
                    slot.state = SlotState::NeedRead;
                }
            }
        }
        if any {
            self.stats.moves = self.stats.moves.wrapping_add(1);
        }
        problem
    }
}

/// Encodes `msg` from `me` to the IA at the end of `answer`; `false` if it does not fit.
fn push_frame(answer: &mut Answer, me: Address, msg: &Message) -> bool {
    let mut buf = [0u8; MAX_FRAME];
    match Frame::new(me, Address::IA, msg.clone()).encode(&mut buf) {
        Ok(n) => buf
            .get(..n)
            .is_some_and(|b| answer.extend_from_slice(b).is_ok()),
        Err(_) => false,
    }
}

/// `true` for the orders the motion part takes (see `motion.rs`).
fn other_is_motion(msg: &Message) -> bool {
    matches!(
        msg,
        Message::Goto(_)
            | Message::RotateTo(_)
            | Message::MoveStraight(_)
            | Message::Stop(_)
            | Message::SetPose(_)
            | Message::SetSpeedLimits(_)
            | Message::SetAccelLimits(_)
            | Message::SetPidGains(_)
    )
}
