//! What the wire says about the chassis's board: the frames it sent, and the orders the IA
//! sent it with the board's answer to each, decoded with the bus protocol's own types (as a
//! logic analyser on the bus would).
use bus_hub::WireEvent;
use bus_protocol::{Address, Decoder, Frame, Message};

/// A frame the board sent, with the wire end time of its last byte (µs).
#[derive(Debug, Clone)]
pub struct BoardFrame {
    /// Wire end of the frame's last byte (µs of run time).
    pub t_us: f64,
    /// What it says.
    pub message: Message,
}

/// An order the IA sent the board, as it arrived on the line, and what the board answered.
#[derive(Debug, Clone)]
pub struct Order {
    /// Wire end of the order's last byte (µs of run time).
    pub t_us: f64,
    /// The order.
    pub message: Message,
    /// The board's first frame after it (its `Ack` or `Nack`, if it answered).
    pub answer: Option<Message>,
}

impl Order {
    /// The board answered `Ack` naming this order's instruction.
    pub fn acknowledged(&self) -> bool {
        matches!(&self.answer, Some(Message::Ack(a))
            if a.instruction == self.message.instruction().code())
    }
}

/// Every frame node `i` drove, decoded from its own characters (`line`: as the receivers got
/// them, else as the node drove them), with the end time of each frame's last character.
fn decode(events: &[WireEvent], keep: impl Fn(u16) -> bool, line: bool) -> Vec<(f64, Frame)> {
    let mut decoders: std::collections::BTreeMap<u16, Decoder> = Default::default();
    let mut out = Vec::new();
    for e in events.iter().filter(|e| keep(e.node.0)) {
        let dec = decoders.entry(e.node.0).or_default();
        let mut ev = dec.push(if line { e.line } else { e.byte });
        while let Some(r) = ev {
            if let Ok(frame) = r {
                out.push((e.end_ns as f64 / 1e3, frame));
            }
            ev = dec.poll();
        }
    }
    out
}

/// The frames the node named `board` sent (`names[i]` is node `i`'s name), as it drove them.
pub fn board_frames(events: &[WireEvent], names: &[String], board: &str) -> Vec<BoardFrame> {
    let is_board = |i: u16| names.get(usize::from(i)).map(String::as_str) == Some(board);
    decode(events, is_board, false)
        .into_iter()
        .map(|(t_us, f)| BoardFrame {
            t_us,
            message: f.message,
        })
        .collect()
}

/// The frames from the IA to bus address `board` on the line, in wire order, each with the
/// board's next frame in `answers` (its answer: the board speaks only when spoken to).
pub fn orders_to(events: &[WireEvent], board: u8, answers: &[BoardFrame]) -> Vec<Order> {
    decode(events, |_| true, true)
        .into_iter()
        .filter(|(_, f)| f.src == Address::IA && f.dst.raw() == board)
        .map(|(t_us, f)| Order {
            t_us,
            answer: answers
                .iter()
                .find(|a| a.t_us > t_us)
                .map(|a| a.message.clone()),
            message: f.message,
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use bus_hub::{NodeId, WireFlags};
    use bus_protocol::{Ack, Instruction, Nack, NackCode, SetSpeedLimits};

    /// The characters of `frame` driven by node `node` from `t_us` on, 10 µs each (1 Mbaud).
    pub(crate) fn chars(node: u16, t_us: u64, frame: Frame) -> Vec<WireEvent> {
        let bytes = frame.to_bytes().expect("encodes");
        bytes
            .iter()
            .enumerate()
            .map(|(k, &b)| {
                let start_ns = (t_us + 10 * k as u64) * 1000;
                WireEvent {
                    node: NodeId(node),
                    byte: b,
                    line: b,
                    start_ns,
                    end_ns: start_ns + 10_000,
                    flags: WireFlags::NONE,
                }
            })
            .collect()
    }

    pub(crate) fn addr(a: u8) -> Address {
        Address::new(a).unwrap()
    }

    fn limits(v: u16) -> Message {
        SetSpeedLimits {
            linear_mm_s: v,
            angular_mrad_s: 1000,
        }
        .into()
    }

    fn ack(i: Instruction) -> Message {
        Ack {
            instruction: i.code(),
        }
        .into()
    }

    #[test]
    fn the_boards_frames_are_its_own_and_end_at_their_last_character() {
        let names = vec!["ia".to_string(), "mf1".to_string()];
        let mut events = chars(0, 0, Frame::new(Address::IA, addr(1), limits(250)));
        events.extend(chars(
            1,
            500,
            Frame::new(addr(1), Address::IA, ack(Instruction::SetSpeedLimits)),
        ));
        let frames = board_frames(&events, &names, "mf1");
        assert_eq!(frames.len(), 1);
        assert!(matches!(frames[0].message, Message::Ack(_)));
        let n = events.len() - chars(0, 0, Frame::new(Address::IA, addr(1), limits(250))).len();
        assert_eq!(frames[0].t_us, 500.0 + 10.0 * n as f64);
        assert!(board_frames(&events, &names, "mf2").is_empty());
    }

    #[test]
    fn an_order_is_acknowledged_only_by_an_ack_of_its_own_instruction() {
        let names = vec!["ia".to_string(), "mf1".to_string()];
        let answers = |m: Message| {
            let mut events = chars(0, 0, Frame::new(Address::IA, addr(1), limits(250)));
            // An order to another board, never answered by this one.
            events.extend(chars(0, 200, Frame::new(Address::IA, addr(2), limits(100))));
            events.extend(chars(1, 400, Frame::new(addr(1), Address::IA, m)));
            let frames = board_frames(&events, &names, "mf1");
            orders_to(&events, 1, &frames)
        };
        let acked = answers(ack(Instruction::SetSpeedLimits));
        assert_eq!(acked.len(), 1, "only the orders to board 1");
        assert!(matches!(
            acked[0].message,
            Message::SetSpeedLimits(SetSpeedLimits {
                linear_mm_s: 250,
                ..
            })
        ));
        assert!(acked[0].acknowledged());
        assert!(!answers(ack(Instruction::Goto))[0].acknowledged());
        let nack = Nack {
            instruction: Instruction::SetSpeedLimits.code(),
            error: NackCode::OutOfRange,
        };
        assert!(!answers(nack.into())[0].acknowledged());
    }

    #[test]
    fn an_unanswered_order_is_not_acknowledged() {
        let events = chars(0, 0, Frame::new(Address::IA, addr(1), limits(250)));
        let orders = orders_to(&events, 1, &[]);
        assert_eq!(orders.len(), 1);
        assert!(orders[0].answer.is_none() && !orders[0].acknowledged());
    }

    #[test]
    fn an_order_is_read_as_the_line_carried_it() {
        // A collision flipped a bit of the order's payload: the CRC fails, the board heard no
        // order, and neither does the judge.
        let mut events = chars(0, 0, Frame::new(Address::IA, addr(1), limits(250)));
        let k = events.len() - 3;
        events[k].line ^= 0x10;
        assert!(orders_to(&events, 1, &[]).is_empty());
    }
}
