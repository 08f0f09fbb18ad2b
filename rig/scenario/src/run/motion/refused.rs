//! The `refused` expectation: the board answers a motion order with `Nack OutOfRange` on the
//! wire, after the order was sent.
use bus_protocol::{Message, NackCode};

use super::common::assertion;
use super::frames::BoardFrame;
use crate::report::Assertion;

/// The board's first `Nack OutOfRange` of `instruction` from `sent_us` on.
pub fn refusal(frames: &[BoardFrame], instruction: u8, sent_us: u64) -> Option<&BoardFrame> {
    frames.iter().find(|f| {
        f.t_us >= sent_us as f64
            && matches!(&f.message, Message::Nack(n)
                if n.instruction == instruction && n.error == NackCode::OutOfRange)
    })
}

/// Stimulus `stimulus` (instruction `instruction`, sent at `sent_us`) was refused.
pub fn judge(stimulus: usize, order: Option<(u8, u64)>, frames: &[BoardFrame]) -> Assertion {
    let nack = order.and_then(|(instruction, sent)| refusal(frames, instruction, sent));
    Assertion {
        limit: "Nack OutOfRange".into(),
        ..assertion(
            format!("stimulus {stimulus}: refused with Nack OutOfRange"),
            nack.is_some(),
            nack.map_or("no Nack OutOfRange".to_string(), |f| f.message.to_string())
                .into(),
            0.0,
            "",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_protocol::{Ack, Instruction, Nack};

    fn nack(t_us: f64, instruction: Instruction, error: NackCode) -> BoardFrame {
        BoardFrame {
            t_us,
            message: Nack {
                instruction: instruction.code(),
                error,
            }
            .into(),
        }
    }

    #[test]
    fn only_an_out_of_range_nack_of_the_order_after_it_is_a_refusal() {
        let goto = Instruction::Goto.code();
        let frames = [
            nack(500.0, Instruction::Goto, NackCode::OutOfRange),
            BoardFrame {
                t_us: 1500.0,
                message: Ack { instruction: goto }.into(),
            },
            nack(1600.0, Instruction::Goto, NackCode::Busy),
            nack(1700.0, Instruction::RotateTo, NackCode::OutOfRange),
        ];
        assert!(
            refusal(&frames, goto, 1000).is_none(),
            "before the order, wrong code or wrong order"
        );
        let a = judge(0, Some((goto, 1000)), &frames);
        assert!(!a.passed && a.measured == "no Nack OutOfRange", "{a:?}");
        let mut frames = frames.to_vec();
        frames.push(nack(1800.0, Instruction::Goto, NackCode::OutOfRange));
        let a = judge(0, Some((goto, 1000)), &frames);
        assert!(a.passed && a.limit == "Nack OutOfRange", "{a:?}");
        assert!(!judge(0, None, &frames).passed, "never sent");
    }
}
