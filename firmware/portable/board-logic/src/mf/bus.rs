//! The bus slave: decode, filter, answer; orders update the PWM ramps and AX-12 jobs. This is
//! the RS485 RX path: no AX-12 or PWM I/O here.

use bus_protocol::{Ack, Instruction, LocalServo, Message, MoveServos, Nack, NackCode, NodeKind};

use super::ax12::SlotState;
use super::{BusOutput, MfBoard, Report, AX12_FIRST_ID, AX12_VALUE_MAX};
use crate::slave::{answer_with, not_supported, Heard};

impl MfBoard {
    /// Feeds one byte received on the RS485 bus at `now_us`. Returns the answer to send at
    /// once, if this byte completed a question to this board.
    pub fn on_bus_byte(&mut self, byte: u8, now_us: u64) -> BusOutput {
        let first = self.rx.byte(byte, now_us);
        self.act(first, now_us)
    }

    /// Discards a partial frame once the bus has been silent for
    /// [`MfConfig::bus_idle_timeout_us`](super::MfConfig::bus_idle_timeout_us) since the last
    /// byte (as [`on_bus_idle`](Self::on_bus_idle)). For the periodic path: calling it early or
    /// often is harmless, and it acts once per silence.
    pub fn check_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let first = self.rx.idle_check(now_us);
        self.act(first, now_us)
    }

    /// The bus went idle (no byte for the idle timeout): a partial frame is discarded.
    pub fn on_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let first = self.rx.idle();
        self.act(first, now_us)
    }

    /// Acts on `first` and every further frame the receiver holds.
    fn act(&mut self, first: Option<Heard>, now_us: u64) -> BusOutput {
        let mut out = BusOutput::default();
        let mut heard = first;
        while let Some(h) = heard {
            self.on_frame(h, now_us, &mut out);
            heard = self.rx.next_heard();
        }
        out
    }

    fn on_frame(&mut self, heard: Heard, now_us: u64, out: &mut BusOutput) {
        let Heard { frame, unicast } = heard;
        let me = self.rx.address();
        if unicast {
            out.question_end = true;
        }
        let reply: Option<Message> = match &frame.message {
            Message::Poll(p) if unicast => {
                out.answer = Some(self.reports.poll_answer(me, p.budget, &mut self.rx.stats));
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
            other if unicast => not_supported(other, NodeKind::MultiFunction),
            _ => None,
        };
        if let Some(msg) = reply {
            if let Some(answer) = answer_with(&mut self.rx.stats, me, &msg) {
                out.answer = Some(answer);
            }
        }
    }

    pub(super) fn queue(&mut self, report: Report) {
        self.reports.push(report, &mut self.rx.stats);
    }

    /// Takes the entries of `m` for this board; returns the reason to refuse part of it.
    fn apply_move(&mut self, m: &MoveServos, now_us: u64) -> Option<NackCode> {
        let mut problem: Option<NackCode> = None;
        let mut any = false;
        let duration_us = m.time_ms as u64 * 1000;
        for s in m.for_board(self.rx.address()) {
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
