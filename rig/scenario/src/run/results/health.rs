//! Bus health, read off the wire once, whoever the master is; the emulated IA's own record
//! only cross-checks it.
use std::collections::BTreeMap;

use run_format::exchange;

use crate::ia::IaRecord;
use crate::report::BusHealth;
use crate::spec::{NodeSpec, Scenario};
use crate::trace::TraceFrame;

/// The run's bus health (`collisions` from the bus's hub) and where the emulated IA's own
/// count disagrees with it (`check_ia`: a run that the IA drove itself, not a replay).
pub(super) fn of_run(
    scenario: &Scenario,
    frames: &[TraceFrame],
    master: &str,
    ia: &IaRecord,
    collisions: u64,
    check_ia: bool,
) -> (BusHealth, Vec<String>) {
    // The boards the master is expected to talk to: the emulated IA's poll list, else every
    // other board of the spec.
    let (boards_polled, window_ns) = scenario
        .nodes
        .iter()
        .find_map(|n| match n {
            NodeSpec::EmulatedIa {
                poll,
                answer_timeout_ms,
                ..
            } => Some((poll.clone(), Some(answer_timeout_ms * 1_000_000))),
            _ => None,
        })
        .unwrap_or_else(|| {
            let qemu = scenario.nodes.iter().filter_map(|n| match n.board() {
                Some((name, address, _)) if name != master => Some(address),
                _ => None,
            });
            (qemu.collect(), None)
        });
    let health = BusHealth {
        collisions,
        discovery_ns: ia.t0_ns,
        ..wire_health(frames, master, &boards_polled, window_ns, ia.t0_ns)
    };
    let warnings = if check_ia {
        cross_check(&health, ia)
    } else {
        Vec::new()
    };
    (health, warnings)
}

/// Bus health read off the wire, as a logic analyser on the bus would count it, whoever the
/// master is (the emulated IA's own record is only a cross-check: see [`cross_check`]). Polls
/// are the master's `Poll` frames (decoded from their bytes) from `since_ns` on; a question is answered when its
/// answer starts within `window_ns` of its end (the master's answer timeout, when the rig knows
/// it); a timeout is an unanswered question to a board of `boards` after the master's
/// discovery: from `since_ns` (the scenario's time zero, when the rig knows it), else once that
/// board has answered (before, it may still be booting); a board of `boards` that never
/// answered is absent. Questions to other addresses (the master scanning) are neither.
fn wire_health(
    frames: &[TraceFrame],
    master: &str,
    boards: &[u8],
    window_ns: Option<u64>,
    since_ns: Option<u64>,
) -> BusHealth {
    let questions = exchange::questions(frames, master);
    let mut seen = std::collections::BTreeSet::new();
    let mut timeouts: BTreeMap<u8, usize> = BTreeMap::new();
    for q in &questions {
        let answered = q.answer.is_some_and(|a| {
            let latency = frames[a].start_ns - frames[q.index].end_ns;
            window_ns.is_none_or(|w| latency <= w)
        });
        let discovered = match since_ns {
            Some(t0) => frames[q.index].start_ns >= t0,
            None => seen.contains(&q.dst),
        };
        if answered {
            seen.insert(q.dst);
        } else if boards.contains(&q.dst) && discovered {
            *timeouts.entry(q.dst).or_insert(0) += 1;
        }
    }
    let is_poll = |f: &TraceFrame| {
        bus_protocol::Frame::decode(&f.bytes)
            .is_ok_and(|d| matches!(d.message, bus_protocol::Message::Poll(_)))
    };
    BusHealth {
        frames: frames.iter().filter(|f| !f.error).count(),
        decode_errors: frames.iter().filter(|f| f.error).count(),
        collisions: 0,
        timeouts: timeouts.values().sum(),
        timeouts_by_address: timeouts,
        polls: questions
            .iter()
            .map(|q| &frames[q.index])
            .filter(|f| since_ns.is_none_or(|t0| f.start_ns >= t0) && is_poll(f))
            .count(),
        absent: boards
            .iter()
            .copied()
            .filter(|b| !seen.contains(b))
            .collect(),
        discovery_ns: None,
    }
}

/// Where the emulated IA's own count (its record) disagrees with the wire's: a warning each
/// (the wire's figures are the report's).
fn cross_check(wire: &BusHealth, ia: &IaRecord) -> Vec<String> {
    let mut out = Vec::new();
    let mut say = |what: &str, wire: String, ia: String| {
        if wire != ia {
            out.push(format!(
                "bus health: the wire shows {what} {wire}, the emulated IA counted {ia} (the report gives the wire's)"
            ));
        }
    };
    say("polls", wire.polls.to_string(), ia.polls.len().to_string());
    say(
        "answer timeouts",
        wire.timeouts.to_string(),
        ia.timeouts.len().to_string(),
    );
    let mut absent = ia.absent.clone();
    absent.sort_unstable();
    say(
        "boards absent",
        format!("{:?}", wire.absent),
        format!("{absent:?}"),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(node: &str, src: u8, dst: u8, start_us: u64, end_us: u64) -> TraceFrame {
        TraceFrame::on_bus(node, src, dst, start_us * 1000, end_us * 1000)
    }

    #[test]
    fn with_a_qemu_master_health_is_read_off_the_wire() {
        let poll = |dst: u8, t: u64| {
            let mut f = frame("ia", 0, dst, t, t + 90);
            let poll = bus_protocol::Frame::new(
                bus_protocol::Address::IA,
                bus_protocol::Address::new(dst).unwrap(),
                bus_protocol::instructions::Poll { budget: 8 },
            );
            f.bytes = poll.to_bytes().unwrap().to_vec();
            f
        };
        let frames = [
            // Board 1 not up yet: not a timeout. An empty address (7): not one either.
            poll(1, 0),
            poll(7, 1_200),
            poll(1, 2_400),
            frame("mf1", 1, 0, 2_510, 2_590),
            poll(3, 2_700),
            frame("mf3", 3, 0, 2_810, 2_890),
            // Board 1 up, then silent: a timeout.
            poll(1, 12_400),
            poll(3, 13_600),
            frame("mf3", 3, 0, 13_710, 13_790),
        ];
        let h = wire_health(&frames, "ia", &[1, 3, 16], None, None);
        assert_eq!(h.polls, 6);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.timeouts_by_address, BTreeMap::from([(1, 1)]));
        assert_eq!(h.absent, vec![16], "the power board never answered");
        assert_eq!(h.frames, 9);
    }

    #[test]
    fn an_answer_past_the_masters_window_is_a_timeout_and_a_disagreeing_ia_is_named() {
        let frames = [
            frame("ia", 0, 1, 0, 90),
            frame("mf1", 1, 0, 110, 190),
            // (µs) Answered 600 µs after the question: within a 1 ms window, not a 500 µs one.
            frame("ia", 0, 1, 1_000, 1_090),
            frame("mf1", 1, 0, 1_690, 1_770),
        ];
        assert_eq!(
            wire_health(&frames, "ia", &[1], Some(1_000_000), None).timeouts,
            0
        );
        let h = wire_health(&frames, "ia", &[1], Some(500_000), None);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.polls, 0, "neither question is a Poll");
        // After a known time zero, a board that never answered times out on every question.
        let silent = [frame("ia", 0, 5, 0, 90), frame("ia", 0, 5, 1_000, 1_090)];
        let h5 = wire_health(&silent, "ia", &[5], Some(1_000_000), Some(500_000));
        assert_eq!((h5.timeouts, h5.absent.clone()), (1, vec![5]), "{h5:?}");
        let ia = IaRecord {
            absent: vec![1],
            ..Default::default()
        };
        let w = cross_check(&h, &ia);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].contains("answer timeouts 1, the emulated IA counted 0"),
            "{w:?}"
        );
        assert!(
            w[1].contains("boards absent [], the emulated IA counted [1]"),
            "{w:?}"
        );
    }
}
