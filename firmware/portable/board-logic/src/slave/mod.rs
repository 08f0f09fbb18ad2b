//! The bus-slave half every board but the IA shares: the RS485 receiver (decode, count what is
//! broken, keep what the IA sent to this board), the queue of reports a `Poll` empties, and the
//! answer it builds. The MF board ([`crate::mf`]) and the power board ([`crate::power`]) each
//! hold one [`SlaveRx`] and one [`ReportQueue`] and decide only what their orders do.
//!
//! Split by concern: the receiver in `rx`, the report queue and the answers in `queue`.

use bus_protocol::{Address, Frame, Message, Nack, NackCode, NodeKind, MAX_FRAME};
use heapless::Vec;

mod queue;
mod rx;

pub use queue::{ReportQueue, ToMessage};
pub use rx::{Heard, SlaveRx};

/// Answer bytes to put on the bus at once (one or more whole frames, at most [`MAX_FRAME`]).
pub type Answer = Vec<u8, MAX_FRAME>;

/// Size of an encoded `NothingToSend` frame (header + CRC, no payload).
pub(crate) const NOTHING_TO_SEND_LEN: usize = bus_protocol::OVERHEAD;

/// Bus counters of a slave board, for logs and the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SlaveStats {
    /// Valid frames heard on the bus (any destination).
    pub frames_ok: u32,
    /// Valid frames addressed to this board or broadcast, and sent by the IA.
    pub frames_for_me: u32,
    /// Valid frames ignored: for another board, or not sent by the IA.
    pub frames_ignored: u32,
    /// Discarded frames: bad CRC.
    pub bad_crc: u32,
    /// Discarded frames: truncated (idle line or a new sync inside).
    pub truncated: u32,
    /// Discarded frames: length byte too large.
    pub too_long: u32,
    /// Discarded frames: unsupported protocol version.
    pub unsupported_version: u32,
    /// Discarded frames: invalid source or destination address.
    pub invalid_address: u32,
    /// Discarded frames: unknown instruction.
    pub unknown_instruction: u32,
    /// Discarded frames: malformed payload.
    pub malformed: u32,
    /// Polls answered.
    pub polls_answered: u32,
    /// Unicast orders answered with `Ack` or `Nack`.
    pub orders_answered: u32,
    /// Reports lost because the queue was full.
    pub reports_dropped: u32,
}

impl SlaveStats {
    /// Total discarded (broken) frames.
    pub fn frames_bad(&self) -> u32 {
        self.bad_crc
            + self.truncated
            + self.too_long
            + self.unsupported_version
            + self.invalid_address
            + self.unknown_instruction
            + self.malformed
    }
}

/// What the bus RX path returns for every byte (or idle event).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BusOutput {
    /// Bytes to transmit now (the answer to a question addressed to this board).
    pub answer: Option<Answer>,
    /// `true` when a valid frame addressed to this board itself (not broadcast) and sent by
    /// the IA ended with this byte: the firmware logs its `rx_end` timestamp here, and its
    /// `tx_start` when it starts sending `answer`.
    pub question_end: bool,
}

#[cfg(feature = "defmt")]
impl defmt::Format for BusOutput {
    fn format(&self, f: defmt::Formatter) {
        match &self.answer {
            Some(a) => defmt::write!(
                f,
                "BusOutput {{ answer: {=[u8]:02x}, question_end: {=bool} }}",
                a.as_slice(),
                self.question_end
            ),
            None => defmt::write!(
                f,
                "BusOutput {{ answer: None, question_end: {=bool} }}",
                self.question_end
            ),
        }
    }
}

/// Encodes `msg` from `me` to the IA at the end of `answer`; `false` if it does not fit.
pub(crate) fn push_frame(answer: &mut Answer, me: Address, msg: &Message) -> bool {
    let mut buf = [0u8; MAX_FRAME];
    match Frame::new(me, Address::IA, msg.clone()).encode(&mut buf) {
        Ok(n) => buf
            .get(..n)
            .is_some_and(|b| answer.extend_from_slice(b).is_ok()),
        Err(_) => false,
    }
}

/// The answer to a unicast order: `reply` as one frame from `me`, counted as answered.
pub(crate) fn answer_with(stats: &mut SlaveStats, me: Address, reply: &Message) -> Option<Answer> {
    let mut answer = Answer::new();
    if push_frame(&mut answer, me, reply) {
        stats.orders_answered = stats.orders_answered.wrapping_add(1);
        Some(answer)
    } else {
        None
    }
}

/// The answer to a unicast order a board of `kind` does not implement: `Nack NotSupported` for
/// an order the IA may send to such a board, nothing for anything else (a frame the protocol
/// does not let the IA send it).
pub(crate) fn not_supported(msg: &Message, kind: NodeKind) -> Option<Message> {
    let i = msg.instruction();
    (i.senders().contains(NodeKind::Ia) && i.addressees().contains(kind)).then(|| {
        Nack {
            instruction: i.code(),
            error: NackCode::NotSupported,
        }
        .into()
    })
}
