//! Questions and answers on the wire: the one pairing rule every report, the replay and the
//! bus-health figures use.
//!
//! A question is a decoded frame from the bus master to one board (not the broadcast
//! address). Its answer is the first decoded frame from that board that starts at or after
//! the question's end and before the master speaks again. Its latency is the time from the
//! question's end (last stop bit) to the answer's start (first start bit), as a logic analyser
//! would measure it.
use crate::Frame;

/// The broadcast address of the bus protocol (`bus_protocol::Address::BROADCAST`): a frame to
/// it asks no board in particular and gets no answer.
pub const BROADCAST: u8 = 0xFF;

/// One question of the bus master and what became of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Question {
    /// Its index in the frames.
    pub index: usize,
    /// The board asked.
    pub dst: u8,
    /// The index of its answer, if it got one.
    pub answer: Option<usize>,
}

/// Every question of `master` in `frames` (wire order), paired with its answer.
pub fn questions(frames: &[Frame], master: &str) -> Vec<Question> {
    let mut out: Vec<Question> = Vec::new();
    let mut open: Option<usize> = None;
    for (i, f) in frames.iter().enumerate() {
        if f.node == master {
            open = match (f.error, f.dst) {
                (false, Some(d)) if d != BROADCAST => {
                    out.push(Question {
                        index: i,
                        dst: d,
                        answer: None,
                    });
                    Some(out.len() - 1)
                }
                _ => None,
            };
            continue;
        }
        if let (Some(k), false, Some(src)) = (open, f.error, f.src) {
            let q = out[k];
            if src == q.dst && f.start_ns >= frames[q.index].end_ns {
                out[k].answer = Some(i);
                open = None;
            }
        }
    }
    out
}

/// Sets `latency_ns` on every answer in `frames` (and clears it elsewhere).
pub fn annotate(frames: &mut [Frame], master: &str) {
    let qs = questions(frames, master);
    for f in frames.iter_mut() {
        f.latency_ns = None;
    }
    for q in qs {
        if let Some(a) = q.answer {
            frames[a].latency_ns = Some(frames[a].start_ns - frames[q.index].end_ns);
        }
    }
}

/// A question and its answer on the wire, from `latency_ns`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Exchange {
    /// The wire.
    pub wire: String,
    /// Node that answered.
    pub node: String,
    /// Question end, ns.
    pub q_end_ns: u64,
    /// Answer start, ns.
    pub a_start_ns: u64,
}

/// The exchanges [`annotate`] found in `frames` (every frame with a `latency_ns`).
pub fn exchanges(frames: &[Frame]) -> Vec<Exchange> {
    frames
        .iter()
        .filter_map(|a| {
            let latency = a.latency_ns?;
            Some(Exchange {
                wire: a.wire.clone(),
                node: a.node.clone(),
                q_end_ns: a.start_ns.saturating_sub(latency),
                a_start_ns: a.start_ns,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn frame(node: &str, src: u8, dst: u8, start_ns: u64, end_ns: u64) -> Frame {
        Frame::on_bus(node, src, dst, start_ns, end_ns)
    }

    #[test]
    fn latency_runs_from_the_question_end_to_the_answer_start() {
        let mut frames = [
            frame("ia", 0, 1, 0, 70_000),
            frame("mf1", 1, 0, 89_000, 189_000),
            // A broadcast gets no answer; a board speaking after it is not answering.
            frame("ia", 0, BROADCAST, 1_000_000, 1_100_000),
            frame("mf1", 1, 0, 1_200_000, 1_300_000),
            // A question nobody answers, then one answered by the wrong board.
            frame("ia", 0, 3, 2_000_000, 2_070_000),
            frame("ia", 0, 3, 3_000_000, 3_070_000),
            frame("mf1", 1, 0, 3_100_000, 3_200_000),
            frame("mf3", 3, 0, 3_300_000, 3_400_000),
        ];
        annotate(&mut frames, "ia");
        let lat: Vec<Option<u64>> = frames.iter().map(|f| f.latency_ns).collect();
        assert_eq!(lat[1], Some(19_000));
        assert_eq!(lat[3], None);
        assert_eq!(lat[6], None);
        assert_eq!(lat[7], Some(230_000));
        assert_eq!(lat.iter().flatten().count(), 2);
        let answered: Vec<(usize, u8, bool)> = questions(&frames, "ia")
            .iter()
            .map(|q| (q.index, q.dst, q.answer.is_some()))
            .collect();
        assert_eq!(answered, vec![(0, 1, true), (4, 3, false), (5, 3, true)]);
        let ex = exchanges(&frames);
        assert_eq!(
            (ex.len(), ex[1].q_end_ns, ex[1].a_start_ns),
            (2, 3_070_000, 3_300_000)
        );
    }

    #[test]
    fn an_answer_that_starts_before_the_question_ends_is_not_one() {
        let mut frames = [
            frame("ia", 0, 1, 0, 70_000),
            frame("mf1", 1, 0, 60_000, 90_000),
        ];
        annotate(&mut frames, "ia");
        assert_eq!(frames[1].latency_ns, None);
    }
}
