//! Host tests of the bus master with time stepped by hand, and a wire simulation against the
//! real MF state machine.

use std::collections::VecDeque;
use std::vec;
use std::vec::Vec;

use bus_protocol::{
    Ack, Address, Frame, Message, MoveServos, NothingToSend, Poll, ServoFault, ServoStatus, Stop,
    MAX_FRAME,
};

use super::*;
use crate::mf::{MfBoard, MfConfig};
use crate::test_util::{bytes_of, mf, NoAx12, NoPwm};

fn nothing_from(a: Address) -> Vec<u8> {
    bytes_of(a, Address::IA, NothingToSend {})
}

/// Records what the master sends (with the time set in `now`) and its events.
#[derive(Default)]
struct Rec {
    now: u64,
    sent: Vec<(u64, Vec<u8>)>,
    events: Vec<MasterEvent>,
}

impl MasterIo for Rec {
    fn send(&mut self, bytes: &[u8]) {
        self.sent.push((self.now, bytes.to_vec()));
    }
    fn event(&mut self, event: MasterEvent) {
        self.events.push(event);
    }
}

impl Rec {
    /// The frames sent, decoded, with their send times.
    fn frames(&self) -> Vec<(u64, Frame)> {
        self.sent
            .iter()
            .map(|(t, b)| (*t, Frame::decode(b).expect("the master sends valid frames")))
            .collect()
    }
    /// (time, destination) of every Poll sent.
    fn polls(&self) -> Vec<(u64, u8)> {
        self.frames()
            .into_iter()
            .filter(|(_, f)| matches!(f.message, Message::Poll(_)))
            .map(|(t, f)| (t, f.dst.raw()))
            .collect()
    }
    fn take_events(&mut self) -> Vec<MasterEvent> {
        std::mem::take(&mut self.events)
    }
}

const CHAR: u64 = 10;
const POLL_US: u64 = 9 * CHAR; // a Poll frame is 9 bytes: 90 µs at 1 Mbaud

/// Runs `m.poll` at `t`.
fn poll_at(m: &mut Master, io: &mut Rec, t: u64) {
    io.now = t;
    m.poll(t, io);
}

/// Feeds `bytes` as a board sends them starting at `start` (each byte arrives at its end),
/// polling after each byte as a firmware would. Returns the time of the last byte.
fn answer(m: &mut Master, io: &mut Rec, bytes: &[u8], start: u64) -> u64 {
    let mut t = start;
    for &b in bytes {
        t += CHAR;
        io.now = t;
        m.on_byte(b, t, io);
        m.poll(t, io);
    }
    t
}

fn expected(addresses: &[u8]) -> Master {
    let mut m = Master::new(MasterConfig::DEFAULT);
    for &a in addresses {
        m.watch(Address::new(a).unwrap(), Watch::Expected).unwrap();
    }
    m
}

/// Runs discovery of `[1, 3]` (both answer 20 µs after each poll); returns the time the
/// last answer ended.
fn discover_1_3(m: &mut Master, io: &mut Rec) -> u64 {
    poll_at(m, io, 0);
    assert_eq!(io.polls(), vec![(0, 1)]);
    let end = answer(m, io, &nothing_from(mf(1)), POLL_US + 20);
    // The silence after the answer before the next poll.
    poll_at(m, io, end + 49);
    assert_eq!(io.polls().len(), 1, "the silence is kept");
    poll_at(m, io, end + 50);
    assert_eq!(io.polls()[1], (end + 50, 3));
    let end = answer(m, io, &nothing_from(mf(3)), end + 50 + POLL_US + 20);
    assert!(!m.discovering());
    end
}

#[test]
fn discovery_polls_until_every_board_answered_then_cycles_start() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let end = discover_1_3(&mut m, &mut io);
    let ev = io.take_events();
    assert!(ev.contains(&MasterEvent::Found {
        address: mf(1),
        at_us: POLL_US + 20 + 80
    }));
    assert!(ev.contains(&MasterEvent::DiscoveryDone {
        at_us: end,
        present: 2
    }));
    assert_eq!(m.presence(mf(1)), Some(Presence::Present));
    assert_eq!(m.presence(mf(3)), Some(Presence::Present));
    // Latency: question end to the answer's first start bit.
    let lat: Vec<u32> = ev
        .iter()
        .filter_map(|e| match e {
            MasterEvent::Answered { latency_us, .. } => Some(*latency_us),
            _ => None,
        })
        .collect();
    assert_eq!(lat, vec![20, 20]);
}

#[test]
fn an_expected_board_silent_through_discovery_is_reported_absent() {
    let mut config = MasterConfig::DEFAULT;
    config.discovery_us = 10_000;
    config.discovery_window_us = 2_000;
    let mut m = Master::new(config);
    m.watch(mf(1), Watch::Expected).unwrap();
    m.watch(mf(5), Watch::Expected).unwrap();
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    let end = answer(&mut m, &mut io, &nothing_from(mf(1)), POLL_US + 20);
    poll_at(&mut m, &mut io, end + 50);
    // Discovery goes on polling both in turn, board 5 each time until its window is over.
    let mut t = end + 50;
    while m.discovering() {
        t += 1;
        poll_at(&mut m, &mut io, t);
    }
    let to_5 = io.polls().iter().filter(|(_, a)| *a == 5).count();
    assert!((3..=5).contains(&to_5), "{:?}", io.polls());
    let to_1 = io.polls().iter().filter(|(_, a)| *a == 1).count();
    assert!(to_1 >= to_5 - 1, "{:?}", io.polls());
    let ev = io.take_events();
    assert!(ev
        .iter()
        .any(|e| matches!(e, MasterEvent::Absent { address, .. } if *address == mf(5))));
    assert!(ev.contains(&MasterEvent::DiscoveryDone {
        at_us: t,
        present: 1
    }));
    assert_eq!(m.presence(mf(5)), Some(Presence::Absent));
    // It is still polled every cycle.
    poll_at(&mut m, &mut io, t);
    assert_eq!(io.polls().last().unwrap().1, 1);
}

#[test]
fn cycles_poll_each_board_in_turn_then_leave_the_bus_silent() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let t0 = discover_1_3(&mut m, &mut io);
    let before = io.polls().len();
    // Cycle 1 starts at t0: board 1 after the silence, board 3 after its answer.
    poll_at(&mut m, &mut io, t0 + 50);
    let end = answer(
        &mut m,
        &mut io,
        &nothing_from(mf(1)),
        t0 + 50 + POLL_US + 18,
    );
    poll_at(&mut m, &mut io, end + 50);
    let end = answer(
        &mut m,
        &mut io,
        &nothing_from(mf(3)),
        end + 50 + POLL_US + 18,
    );
    assert_eq!(
        io.polls()[before..],
        [(t0 + 50, 1), (end - 80 - 18 - POLL_US, 3)]
    );
    // Then silence until the next cycle, 10 ms after the first.
    assert_eq!(m.next_deadline_us(), Some(t0 + 10_000));
    for t in (end..t0 + 10_000).step_by(97) {
        poll_at(&mut m, &mut io, t);
    }
    assert_eq!(io.polls().len(), before + 2, "nothing sent in the silence");
    poll_at(&mut m, &mut io, t0 + 10_000);
    assert_eq!(io.polls().last(), Some(&(t0 + 10_000, 1)));
    assert!(m.exchange_open());
    assert_eq!(m.stats().cycles, 2);
}

#[test]
fn no_answer_within_the_window_is_a_timeout_and_the_next_board_is_polled() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let t0 = discover_1_3(&mut m, &mut io);
    io.take_events();
    let sent = t0 + 50;
    poll_at(&mut m, &mut io, sent);
    // The answer must start within 1 ms of the question's end: a byte ending 10 µs later.
    let last_chance = sent + POLL_US + 1_000 + CHAR;
    poll_at(&mut m, &mut io, last_chance - 1);
    assert!(m.exchange_open());
    assert!(io
        .events
        .iter()
        .all(|e| !matches!(e, MasterEvent::Timeout { .. })));
    poll_at(&mut m, &mut io, last_chance);
    assert!(io.events.contains(&MasterEvent::Timeout {
        address: mf(1),
        question: Question::Poll,
        sent_us: sent,
        misses: 1
    }));
    // Board 3 is polled at once (the silence is long over).
    assert_eq!(io.polls().last(), Some(&(last_chance, 3)));
    assert_eq!(m.presence(mf(1)), Some(Presence::Present), "one miss");
}

#[test]
fn an_answer_starting_at_the_window_edge_counts() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    answer(&mut m, &mut io, &nothing_from(mf(1)), POLL_US + 1_000);
    assert!(io.events.iter().any(|e| matches!(
        e,
        MasterEvent::Answered {
            latency_us: 1_000,
            ..
        }
    )));
}

/// Runs one cycle of `[1, 3]` from `start` where board 1 answers if `answers_1`.
fn cycle(m: &mut Master, io: &mut Rec, start: u64, answers_1: bool) {
    poll_at(m, io, start);
    assert_eq!(io.polls().last(), Some(&(start, 1)));
    let t = if answers_1 {
        answer(m, io, &nothing_from(mf(1)), start + POLL_US + 18) + 50
    } else {
        start + POLL_US + 1_000 + CHAR
    };
    poll_at(m, io, t);
    assert_eq!(io.polls().last(), Some(&(t, 3)));
    answer(m, io, &nothing_from(mf(3)), t + POLL_US + 18);
}

#[test]
fn a_board_missing_three_polls_in_a_row_is_absent_then_back_when_it_answers() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let t0 = discover_1_3(&mut m, &mut io);
    cycle(&mut m, &mut io, t0 + 50, true);
    // Two misses, an answer (the count restarts), then three misses.
    for (k, answers) in [false, false, true, false, false, false].iter().enumerate() {
        cycle(&mut m, &mut io, t0 + 10_000 * (k as u64 + 1), *answers);
    }
    let ev = io.take_events();
    let absent: Vec<_> = ev
        .iter()
        .filter(|e| matches!(e, MasterEvent::Absent { .. }))
        .collect();
    assert_eq!(absent.len(), 1, "{absent:?}");
    assert!(
        matches!(absent[0], MasterEvent::Absent { address, misses: 3, .. } if *address == mf(1))
    );
    assert_eq!(m.presence(mf(1)), Some(Presence::Absent));
    // Still polled once per cycle; it misses again (no new report), then answers: back.
    cycle(&mut m, &mut io, t0 + 70_000, false);
    cycle(&mut m, &mut io, t0 + 80_000, true);
    let ev = io.take_events();
    assert!(!ev.iter().any(|e| matches!(e, MasterEvent::Absent { .. })));
    assert!(ev
        .iter()
        .any(|e| matches!(e, MasterEvent::Back { address, .. } if *address == mf(1))));
    assert_eq!(m.presence(mf(1)), Some(Presence::Present));
    let b = m.boards().next().unwrap();
    assert_eq!((b.misses, b.timeouts), (0, 6));
}

#[test]
fn orders_wait_for_the_exchange_and_the_silence_and_go_before_the_next_poll() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let t0 = discover_1_3(&mut m, &mut io);
    poll_at(&mut m, &mut io, t0 + 50);
    // Queued while the poll to 1 is open.
    let mv = MoveServos::new(1000, &[(12, 12546, 0)]).unwrap();
    m.push_order(&Frame::new(Address::IA, Address::BROADCAST, mv))
        .unwrap();
    m.push_order(&Frame::new(Address::IA, mf(3), Stop {}))
        .unwrap();
    poll_at(&mut m, &mut io, t0 + 200);
    assert_eq!(io.sent.len(), 3, "nothing while the exchange is open");
    let end = answer(
        &mut m,
        &mut io,
        &nothing_from(mf(1)),
        t0 + 50 + POLL_US + 18,
    );
    poll_at(&mut m, &mut io, end + 49);
    assert_eq!(io.sent.len(), 3, "nor in the silence");
    // The broadcast, then (after its wire time and the silence) the order to board 3.
    poll_at(&mut m, &mut io, end + 50);
    let (t_mv, f) = io.frames().last().cloned().unwrap();
    assert_eq!((t_mv, f.dst), (end + 50, Address::BROADCAST));
    assert!(!m.exchange_open(), "a broadcast is not answered");
    let mv_end = t_mv + 8 * CHAR + 8 * CHAR; // 16 bytes: 3 + 5 payload + 8 overhead
    poll_at(&mut m, &mut io, mv_end + 49);
    assert_eq!(io.sent.len(), 4);
    poll_at(&mut m, &mut io, mv_end + 50);
    let (_, f) = io.frames().last().cloned().unwrap();
    assert_eq!(f.message, Message::Stop(Stop {}));
    assert!(m.exchange_open(), "an order to one board awaits its answer");
    let ack = bytes_of(mf(3), Address::IA, Ack { instruction: 0x22 });
    let end = answer(&mut m, &mut io, &ack, mv_end + 50 + 8 * CHAR + 18);
    assert!(!m.exchange_open());
    let ev = io.take_events();
    assert!(ev
        .iter()
        .any(|e| matches!(e, MasterEvent::Received { frame, .. }
        if frame.message == Message::Ack(Ack { instruction: 0x22 }))));
    assert!(ev.iter().any(|e| matches!(
        e,
        MasterEvent::Answered {
            question: Question::Order,
            frames: 1,
            ..
        }
    )));
    // Then the cycle goes on with board 3's poll.
    poll_at(&mut m, &mut io, end + 50);
    assert_eq!(io.polls().last(), Some(&(end + 50, 3)));
    assert_eq!(m.stats().orders, 2);
}

#[test]
fn raw_orders_go_out_as_they_are_and_only_a_valid_unicast_frame_awaits_an_answer() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    m.push_raw(&[0xA5, 0x51, 0x01, 0x00, 0x10, 0x00, 0xBA, 0xD0])
        .unwrap();
    m.push_raw(&bytes_of(Address::IA, mf(1), Stop {})).unwrap();
    poll_at(&mut m, &mut io, 0);
    assert_eq!(
        io.sent[0].1,
        [0xA5, 0x51, 0x01, 0x00, 0x10, 0x00, 0xBA, 0xD0]
    );
    assert!(!m.exchange_open());
    assert!(io.events.contains(&MasterEvent::OrderSent {
        to: None,
        awaits_answer: false,
        at_us: 0
    }));
    poll_at(&mut m, &mut io, 80 + 50);
    assert!(m.exchange_open());
    assert_eq!(
        m.push_raw(&[0u8; MAX_FRAME + 1]),
        Err(OrderError::TooLong),
        "too long for one frame"
    );
}

#[test]
fn a_poll_answer_carries_up_to_the_budget_and_ends_with_nothing_to_send() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    let (_, f) = io.frames()[0].clone();
    assert_eq!(f.message, Message::Poll(Poll { budget: 8 }));
    let status = ServoStatus {
        servo: bus_protocol::GlobalServoId::new(17).unwrap(),
        fault: ServoFault::NoResponse,
        device_error: 0,
        position: 0,
    };
    let mut bytes = bytes_of(mf(1), Address::IA, status);
    bytes.extend(bytes_of(mf(1), Address::IA, status));
    bytes.extend(nothing_from(mf(1)));
    let first_end = POLL_US + 20 + 13 * CHAR;
    answer(&mut m, &mut io, &bytes, POLL_US + 20);
    assert!(!m.exchange_open(), "closed by NothingToSend");
    let received: Vec<_> = io
        .events
        .iter()
        .filter_map(|e| match e {
            MasterEvent::Received { frame, at_us } => Some((*at_us, frame.message.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(
        received,
        vec![
            (first_end, Message::ServoStatus(status)),
            (first_end + 13 * CHAR, Message::ServoStatus(status))
        ]
    );
    assert!(io.events.iter().any(|e| matches!(
        e,
        MasterEvent::Answered {
            frames: 3,
            latency_us: 20,
            ..
        }
    )));

    // With budget 1 a single report ends the answer.
    let mut config = MasterConfig::DEFAULT;
    config.budget = 1;
    let mut m = Master::new(config);
    m.watch(mf(1), Watch::Expected).unwrap();
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    answer(
        &mut m,
        &mut io,
        &bytes_of(mf(1), Address::IA, status),
        POLL_US + 20,
    );
    assert!(!m.exchange_open());
}

#[test]
fn an_answer_that_stops_short_ends_after_the_window_of_silence() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    let status = ServoStatus {
        servo: bus_protocol::GlobalServoId::new(17).unwrap(),
        fault: ServoFault::Ok,
        device_error: 0,
        position: 512,
    };
    let end = answer(
        &mut m,
        &mut io,
        &bytes_of(mf(1), Address::IA, status),
        POLL_US + 20,
    );
    assert!(
        m.exchange_open(),
        "the budget is not used and no NothingToSend came"
    );
    let answered = |io: &Rec| {
        io.events
            .iter()
            .any(|e| matches!(e, MasterEvent::Answered { frames: 1, .. }))
    };
    poll_at(&mut m, &mut io, end + 999);
    assert!(m.exchange_open() && !answered(&io));
    poll_at(&mut m, &mut io, end + 1_000);
    assert!(answered(&io));
}

#[test]
fn a_broken_answer_is_reported_and_counted_as_a_timeout() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    let t0 = discover_1_3(&mut m, &mut io);
    io.take_events();
    poll_at(&mut m, &mut io, t0 + 50);
    let mut bad = nothing_from(mf(1));
    let n = bad.len();
    bad[n - 1] ^= 0xFF;
    let end = answer(&mut m, &mut io, &bad, t0 + 50 + POLL_US + 18);
    assert!(io.events.iter().any(|e| matches!(
        e,
        MasterEvent::BadFrame {
            error: bus_protocol::DecodeError::BadCrc { .. },
            ..
        }
    )));
    assert!(
        m.exchange_open(),
        "the window of silence after it is still open"
    );
    poll_at(&mut m, &mut io, end + 1_000);
    assert!(io.events.iter().any(|e| matches!(
        e,
        MasterEvent::Timeout { address, misses: 1, .. } if *address == mf(1)
    )));
    assert_eq!(m.stats().bad_frames, 1);
    assert_eq!(io.polls().last(), Some(&(end + 1_000, 3)));
}

#[test]
fn a_good_answer_inside_garbage_is_found_and_a_cut_frame_is_truncated() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    let mut bytes = vec![0x00, 0xA5, 0x13, 0x37];
    bytes.extend(nothing_from(mf(1)));
    answer(&mut m, &mut io, &bytes, POLL_US + 20);
    assert!(!m.exchange_open());
    assert!(io
        .events
        .iter()
        .any(|e| matches!(e, MasterEvent::Answered { frames: 1, .. })));
    // Half a frame then silence: discarded at the idle timeout.
    let t = 5_000;
    let half = &nothing_from(mf(1))[..4];
    let end = answer(&mut m, &mut io, half, t);
    assert_eq!(m.next_deadline_us(), Some(end + 40));
    poll_at(&mut m, &mut io, end + 40);
    assert!(io.events.iter().any(|e| matches!(
        e,
        MasterEvent::BadFrame {
            error: bus_protocol::DecodeError::Truncated { .. },
            ..
        }
    )));
}

#[test]
fn frames_nobody_asked_for_are_stray() {
    let mut m = expected(&[1, 3]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    // Board 3 speaks while board 1 is polled; then board 1 answers.
    let end = answer(&mut m, &mut io, &nothing_from(mf(3)), POLL_US + 20);
    assert!(m.exchange_open());
    answer(&mut m, &mut io, &nothing_from(mf(1)), end);
    assert!(!m.exchange_open());
    assert_eq!(m.stats().stray_frames, 1);
    assert!(io.events.contains(&MasterEvent::Stray {
        src: mf(3),
        dst: Address::IA,
        at_us: end
    }));
    // The master's own frames heard back (local echo) are ignored.
    let echo = bytes_of(Address::IA, mf(1), Poll { budget: 8 });
    answer(&mut m, &mut io, &echo, 20_000);
    assert_eq!(m.stats().stray_frames, 1);
}

#[test]
fn scanning_finds_the_boards_there_and_probes_the_others_now_and_then() {
    let mut config = MasterConfig::DEFAULT;
    config.discovery_us = 20_000;
    config.probe_every_cycles = 2;
    let mut m = Master::scanning_all(config);
    assert_eq!(m.boards().count(), 16);
    let mut io = Rec::default();
    let mut t = 0;
    let there = [1u8, 3];
    // Drive by the master's own deadlines; boards 1 and 3 answer 20 µs after their polls.
    let mut answered = 0;
    while t < 100_000 {
        poll_at(&mut m, &mut io, t);
        if let Some((sent, f)) = io.frames().last().cloned() {
            if sent == t && matches!(f.message, Message::Poll(_)) && there.contains(&f.dst.raw()) {
                t = answer(&mut m, &mut io, &nothing_from(f.dst), t + POLL_US + 20);
                answered += 1;
                continue;
            }
        }
        t = m.next_deadline_us().unwrap().max(t + 1);
    }
    assert!(answered > 10);
    let found: Vec<_> = io
        .events
        .iter()
        .filter_map(|e| match e {
            MasterEvent::Found { address, .. } => Some(address.raw()),
            _ => None,
        })
        .collect();
    assert_eq!(found, vec![1, 3]);
    assert_eq!(m.presence(mf(2)), Some(Presence::Unknown));
    assert!(!io
        .events
        .iter()
        .any(|e| matches!(e, MasterEvent::Absent { .. })));
    // After discovery: every cycle polls 1 and 3; every second cycle also one other address,
    // in turn.
    let done = io
        .events
        .iter()
        .find_map(|e| match e {
            MasterEvent::DiscoveryDone { at_us, .. } => Some(*at_us),
            _ => None,
        })
        .unwrap();
    assert!((20_000..21_100).contains(&done), "{done}");
    let after: Vec<u8> = io
        .polls()
        .into_iter()
        .filter(|(t, _)| *t >= done)
        .map(|(_, a)| a)
        .collect();
    let probes: Vec<u8> = after
        .iter()
        .copied()
        .filter(|a| !there.contains(a))
        .collect();
    assert_eq!(probes, vec![2, 4, 5, 6], "{after:?}");
    assert_eq!(after.iter().filter(|&&a| a == 1).count(), 8, "{after:?}");
}

#[test]
fn stopping_the_cycles_lets_the_master_finish() {
    let mut m = expected(&[1]);
    let mut io = Rec::default();
    poll_at(&mut m, &mut io, 0);
    let end = answer(&mut m, &mut io, &nothing_from(mf(1)), POLL_US + 20);
    m.stop_cycles_at(end + 25_000);
    let mut t = end;
    while !m.is_done(t) {
        poll_at(&mut m, &mut io, t);
        if io.sent.last().is_some_and(|(s, _)| *s == t) {
            t = answer(&mut m, &mut io, &nothing_from(mf(1)), t + POLL_US + 20);
            continue;
        }
        t = m.next_deadline_us().expect("something is due").max(t + 1);
    }
    // Cycles at discovery's end, +10 ms, +20 ms; none at +30 ms.
    assert_eq!(io.polls().len(), 4, "{:?}", io.polls());
    assert_eq!(m.next_deadline_us(), None);
}

// ---- The master against the real MF state machine, on a simulated wire ----

/// A half-duplex wire at 1 Mbaud: every byte takes 10 µs, a sender's bytes go back to back;
/// `log` keeps (start, end, sender) of every byte.
struct Wire {
    /// Bytes in flight: (end time, sender, byte), in time order.
    queue: VecDeque<(u64, u8, u8)>,
    busy_until: u64,
    /// (start, end, sender) of every burst.
    log: Vec<(u64, u64, u8)>,
}

impl Wire {
    fn put(&mut self, at: u64, sender: u8, bytes: &[u8]) {
        let first = at.max(self.busy_until);
        let mut start = first;
        for &b in bytes {
            self.queue.push_back((start + CHAR, sender, b));
            start += CHAR;
        }
        self.log.push((first, start, sender));
        self.busy_until = start;
    }
}

#[test]
fn against_two_mf_boards_every_poll_is_answered_and_the_silences_hold() {
    let mut master = expected(&[1, 3]);
    let mut boards = [
        MfBoard::new(mf(1), MfConfig::DEFAULT),
        MfBoard::new(mf(3), MfConfig::DEFAULT),
    ];
    let mut wire = Wire {
        queue: VecDeque::new(),
        busy_until: 0,
        log: Vec::new(),
    };
    let mut io = Rec::default();
    let mut t = 0u64;
    let mut sent_orders = false;
    let end = 200_000;
    while t < end {
        // Deliver what ended by now to everyone but its sender.
        while wire.queue.front().is_some_and(|(e, _, _)| *e <= t) {
            let (e, sender, byte) = wire.queue.pop_front().unwrap();
            if sender != 0 {
                io.now = e;
                master.on_byte(byte, e, &mut io);
            }
            for b in boards.iter_mut() {
                if b.address().raw() == sender {
                    continue;
                }
                let out = b.on_bus_byte(byte, e);
                if let Some(a) = out.answer {
                    // The board's processing time before its answer starts.
                    wire.put(e + 18, b.address().raw(), &a);
                }
            }
        }
        for b in boards.iter_mut() {
            let _ = b.check_bus_idle(t);
            b.poll(t, &mut NoPwm, &mut NoAx12);
        }
        if !sent_orders && t >= 50_000 {
            sent_orders = true;
            let mv = MoveServos::new(500, &[(12, 13000, 0), (38, 300, 0)]).unwrap();
            master
                .push_order(&Frame::new(Address::IA, Address::BROADCAST, mv))
                .unwrap();
            // Board 1 refuses an out-of-range destination with a Nack.
            let bad = MoveServos::new(500, &[(14, 60000, 0)]).unwrap();
            master
                .push_order(&Frame::new(Address::IA, mf(1), bad))
                .unwrap();
        }
        io.now = t;
        let before = io.sent.len();
        master.poll(t, &mut io);
        for (_, bytes) in io.sent[before..].iter() {
            wire.put(t, 0, bytes);
        }
        let next = [
            master.next_deadline_us(),
            wire.queue.front().map(|(e, _, _)| *e),
            Some(t + 1_000),
        ]
        .into_iter()
        .flatten()
        .min()
        .unwrap();
        t = next.max(t + 1);
    }
    let ev = &io.events;
    let timeouts = ev
        .iter()
        .filter(|e| matches!(e, MasterEvent::Timeout { .. }))
        .count();
    assert_eq!(timeouts, 0);
    let answers: Vec<u32> = ev
        .iter()
        .filter_map(|e| match e {
            MasterEvent::Answered { latency_us, .. } => Some(*latency_us),
            _ => None,
        })
        .collect();
    // 2 discovery polls, 2 per 10 ms cycle over ~200 ms, 1 order.
    assert!(answers.len() >= 40, "{}", answers.len());
    assert!(answers.iter().all(|&l| l == 18), "{answers:?}");
    assert!(ev
        .iter()
        .any(|e| matches!(e, MasterEvent::Received { frame, .. }
        if matches!(frame.message, Message::Nack(_)))));
    assert_eq!(master.stats().bad_frames, 0);
    assert_eq!(master.stats().stray_frames, 0);
    // No two bursts overlap, and the master speaks only after 50 µs of silence.
    for w in wire.log.windows(2) {
        let ((_, end_a, _), (start_b, _, b)) = (w[0], w[1]);
        assert!(start_b >= end_a, "overlap: {w:?}");
        if b == 0 {
            assert!(
                start_b - end_a >= 50,
                "the master spoke {} µs after the last byte",
                start_b - end_a
            );
        }
    }
    assert!(wire.log.iter().filter(|(_, _, s)| *s == 0).count() >= 40);
}
