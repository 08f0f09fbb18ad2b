//! Host tests of the MF board state machine with a fake PWM, the `emulators` AX-12 bus and a
//! fake clock.

use std::collections::VecDeque;
use std::vec::Vec;

use bus_protocol::{
    Address, Decoder, Frame, Message, MoveServos, Nack, NackCode, NothingToSend, Poll, ServoFault,
    ServoStatus,
};
use dynamixel::{
    addr, moving_speed_for, units::move_time_ms, Command, ErrorFlags, InstructionPacket,
};
use emulators::{Ax12, Ax12Bus};
use proptest::prelude::*;

use crate::mf::*;
use crate::test_util::{bytes_of, mf};

const T0: u64 = 10_000;

/// The seed's `Move_3_Servos(12, 12546, 0, 17, 512, 200, 38, 125, 300, 1000)`, broadcast.
fn seed_frame() -> Vec<u8> {
    let m = MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]).unwrap();
    let b = bytes_of(Address::IA, Address::BROADCAST, m);
    assert_eq!(b[5], 18, "seed data length");
    b
}

fn poll_frame(dst: Address, budget: u8) -> Vec<u8> {
    bytes_of(Address::IA, dst, Poll { budget })
}

/// Feeds bytes at `now`; returns every output that carried something.
fn feed(board: &mut MfBoard, bytes: &[u8], now: u64) -> Vec<BusOutput> {
    bytes
        .iter()
        .map(|&b| board.on_bus_byte(b, now))
        .filter(|o| o.answer.is_some() || o.question_end)
        .collect()
}

fn decode_all(bytes: &[u8]) -> Vec<Frame> {
    let mut dec = Decoder::new();
    let frames: Vec<_> = dec.events(bytes).map(|r| r.unwrap()).collect();
    assert!(dec.idle().is_none());
    frames
}

/// Polls `board` and returns the decoded answer frames (asserting they go to the IA).
fn poll_board(board: &mut MfBoard, budget: u8, now: u64) -> Vec<Message> {
    let outs = feed(board, &poll_frame(board.address(), budget), now);
    assert_eq!(outs.len(), 1, "exactly one output, on the last byte");
    assert!(outs[0].question_end);
    let answer = outs[0].answer.as_ref().expect("a poll is answered");
    decode_all(answer)
        .into_iter()
        .map(|f| {
            assert_eq!(f.dst, Address::IA);
            assert_eq!(f.src, board.address());
            f.message
        })
        .collect()
}

#[derive(Default)]
struct FakePwm {
    calls: Vec<(u64, u8, u16)>,
    now: u64,
}

impl ServoPwm for FakePwm {
    fn set_pulse(&mut self, channel: u8, pulse_tenth_us: u16) {
        self.calls.push((self.now, channel, pulse_tenth_us));
    }
}

/// The AX-12 bus of the `emulators` crate (servos with their real control table, moving, and
/// answering after their return delay) behind the board's [`Ax12Port`], on the tests' clock,
/// with a record of what the board sent and when. Faults: `silent` and `corrupt` use the
/// emulator's own injection (drop / corrupt the reply to that many next instructions);
/// `wrong_id` (a reply carrying another servo's ID, which the emulator does not model) is
/// applied here to the next reply, with its checksum recomputed.
struct EmuAx12 {
    bus: Ax12Bus,
    sent: Vec<(u64, InstructionPacket)>,
    rx: VecDeque<u8>,
    now: u64,
    /// Drop the replies to this many next instructions.
    silent: u32,
    /// Corrupt the checksum of the replies to this many next instructions.
    corrupt: u32,
    /// Answer with this ID instead of the right one, once.
    wrong_id: Option<u8>,
}

impl EmuAx12 {
    fn with(servos: &[(u8, u16)]) -> Self {
        let mut bus = Ax12Bus::new();
        for &(id, pos) in servos {
            bus.add(Ax12::with_position(id, pos));
        }
        EmuAx12 {
            bus,
            sent: Vec::new(),
            rx: VecDeque::new(),
            now: 0,
            silent: 0,
            corrupt: 0,
            wrong_id: None,
        }
    }

    fn reg16(&self, id: u8, address: u8) -> u16 {
        self.bus
            .servo(id)
            .and_then(|s| s.register(address))
            .expect("servo and register exist")
    }

    fn packets_to(&self, id: u8) -> Vec<&InstructionPacket> {
        self.sent
            .iter()
            .filter(|(_, p)| p.id == id)
            .map(|(_, p)| p)
            .collect()
    }
}

impl Ax12Port for EmuAx12 {
    fn send(&mut self, bytes: &[u8]) {
        let before = self.bus.instructions().len();
        self.bus.step(self.now);
        self.bus.on_bytes(bytes, self.now);
        let got = &self.bus.instructions()[before..];
        assert_eq!(got.len(), 1, "one whole valid packet per send");
        assert!(
            self.bus.decode_errors().is_empty(),
            "board sends valid packets"
        );
        let pkt = got[0].clone();
        if self.silent > 0 {
            self.silent -= 1;
            self.bus.drop_next_reply(pkt.id);
        } else if self.corrupt > 0 {
            self.corrupt -= 1;
            self.bus.corrupt_next_reply(pkt.id);
        }
        self.sent.push((self.now, pkt));
    }

    fn recv(&mut self) -> Option<u8> {
        if self.rx.is_empty() {
            self.bus.step(self.now);
            let mut reply = self.bus.poll(self.now);
            if let (Some(id), true) = (self.wrong_id, reply.len() >= 6) {
                self.wrong_id = None;
                reply[2] = id;
                let n = reply.len();
                let sum: u8 = reply[2..n - 1].iter().fold(0u8, |a, &b| a.wrapping_add(b));
                reply[n - 1] = !sum;
            }
            self.rx.extend(reply);
        }
        self.rx.pop_front()
    }
}

/// Runs `poll` every `step` µs from `from` to `to` inclusive.
fn run(board: &mut MfBoard, pwm: &mut FakePwm, ax: &mut EmuAx12, from: u64, to: u64, step: u64) {
    let mut t = from;
    while t <= to {
        pwm.now = t;
        ax.now = t;
        board.poll(t, pwm, ax);
        t += step;
    }
}

fn write_of(p: &InstructionPacket) -> (u8, Vec<u8>) {
    match &p.command {
        Command::Write { address, data } => (*address, data.to_vec()),
        other => panic!("expected a WRITE, got {other:?}"),
    }
}

fn assert_read_position(p: &InstructionPacket, id: u8) {
    assert_eq!(p.id, id);
    assert_eq!(
        p.command,
        Command::Read {
            address: addr::PRESENT_POSITION,
            length: 2
        }
    );
}

fn le(words: &[u16]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

#[test]
fn board1_seed_move_pwm_ramp_and_ax12_id7() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let start = MfConfig::default().pwm_start_pulse[2];
    let mut pwm = FakePwm::default();
    let mut ax = EmuAx12::with(&[(7, 100), (8, 900)]);
    let outs = feed(&mut board, &seed_frame(), T0);
    assert!(outs.is_empty(), "broadcast: no answer, not a question");
    run(
        &mut board,
        &mut pwm,
        &mut ax,
        T0 + 1000,
        T0 + 1_100_000,
        1000,
    );

    // PWM: only channel 2, linear from the start pulse, reaching 12546 exactly at t0 + 1000 ms.
    assert!(pwm.calls.iter().all(|&(_, ch, _)| ch == 2));
    let (t_first, _, p_first) = pwm.calls[0];
    assert_eq!(t_first, T0 + 1000);
    let expect_first = start as i64 + (12546 - start as i64) * 1000 / 1_000_000;
    assert_eq!(p_first as i64, expect_first);
    let reached: Vec<_> = pwm.calls.iter().filter(|c| c.2 == 12546).collect();
    assert_eq!(
        reached.len(),
        1,
        "set once at the destination, then unchanged"
    );
    assert_eq!(reached[0].0, T0 + 1_000_000);
    assert_eq!(pwm.calls.last().unwrap().2, 12546);
    // Every value is the ramp at its instant; one update per 20 ms servo frame, plus the end.
    let ramp = |t: u64| start as i64 + (12546 - start as i64) * (t - T0) as i64 / 1_000_000;
    for &(t, _, p) in &pwm.calls {
        assert_eq!(p as i64, ramp(t), "pulse at {t}");
    }
    for w in pwm.calls.windows(2) {
        let gap = w[1].0 - w[0].0;
        assert!(
            gap == 20_000 || w[1].0 == T0 + 1_000_000,
            "update gap {gap} µs"
        );
    }
    assert_eq!(pwm.calls.len(), 1 + 999_000 / 20_000 + 1);
    assert!(pwm.calls.windows(2).all(|w| w[1].2 < w[0].2), "monotonic");
    assert_eq!(board.pwm_output(2), 12546);

    // AX-12: READ present position of 7, then one WRITE goal/speed/torque. Nothing to ID 8.
    assert!(ax.packets_to(8).is_empty());
    let to7 = ax.packets_to(7);
    assert_eq!(to7.len(), 2);
    assert_read_position(to7[0], 7);
    let (t_write, _) = ax.sent[1];
    let remaining_ms = ((T0 + 1_000_000 - t_write) / 1000) as u16;
    let speed = moving_speed_for(100, 512, remaining_ms);
    assert_eq!(
        write_of(to7[1]),
        (addr::GOAL_POSITION, le(&[512, speed, 200]))
    );
    // Independent check of the speed: the move takes at most the time, within 5 %.
    let t = move_time_ms(100, 512, speed);
    assert!((950..=1000).contains(&t), "move time {t} ms");
    assert_eq!(ax.reg16(7, addr::GOAL_POSITION), 512);
    assert_eq!(ax.reg16(7, addr::TORQUE_LIMIT), 200);
    assert!(board.is_idle(T0 + 1_100_000));
    assert_eq!(
        poll_board(&mut board, 8, T0 + 1_200_000),
        [NothingToSend {}.into()]
    );
    assert_eq!(board.stats().moves, 1);
    assert_eq!(board.stats().ax12_failures, 0);
}

#[test]
fn board3_seed_move_ax12_id8_torque_300() {
    let mut board = MfBoard::new(mf(3), MfConfig::default());
    let mut pwm = FakePwm::default();
    let mut ax = EmuAx12::with(&[(7, 100), (8, 900)]);
    feed(&mut board, &seed_frame(), T0);
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 20_000, 1000);
    assert!(pwm.calls.is_empty(), "servo 12 is on board 1");
    assert!(ax.packets_to(7).is_empty(), "servo 17 is on board 1");
    let to8 = ax.packets_to(8);
    assert_eq!(to8.len(), 2);
    assert_read_position(to8[0], 8);
    let remaining_ms = ((T0 + 1_000_000 - ax.sent[1].0) / 1000) as u16;
    let speed = moving_speed_for(900, 125, remaining_ms);
    assert_eq!(
        write_of(to8[1]),
        (addr::GOAL_POSITION, le(&[125, speed, 300]))
    );
    assert_eq!(ax.reg16(8, addr::TORQUE_LIMIT), 300);
}

#[test]
fn torque_zero_leaves_torque_limit() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 0), (9, 1000)]));
    let before = ax.reg16(7, addr::TORQUE_LIMIT);
    let m = MoveServos::new(500, &[(17, 300, 0), (19, 10, 0)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    // Reads first (7 then 9), then the writes back to back.
    let kinds: Vec<_> = ax
        .sent
        .iter()
        .map(|(_, p)| (p.id, matches!(p.command, Command::Read { .. })))
        .collect();
    assert_eq!(kinds, [(7, true), (9, true), (7, false), (9, false)]);
    let (a, data) = write_of(&ax.sent[2].1);
    assert_eq!(a, addr::GOAL_POSITION);
    assert_eq!(data.len(), 4);
    assert_eq!(&data[..2], &300u16.to_le_bytes());
    assert_ne!(
        u16::from_le_bytes([data[2], data[3]]),
        0,
        "never 0 = no control"
    );
    assert_eq!(ax.reg16(7, addr::TORQUE_LIMIT), before);
    assert_eq!(ax.reg16(9, addr::GOAL_POSITION), 10);
}

#[test]
fn missing_status_retries_then_reports_on_next_poll() {
    let cfg = MfConfig::default();
    let mut board = MfBoard::new(mf(1), cfg);
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    ax.silent = u32::MAX;
    let m = MoveServos::new(1000, &[(17, 512, 200)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 30_000, 1000);
    let attempts = 1 + cfg.ax12_retries as usize;
    assert_eq!(ax.sent.len(), attempts, "no WRITE after a failed READ");
    for (i, (_, p)) in ax.sent.iter().enumerate() {
        assert_read_position(p, 7);
        if i > 0 {
            let gap = ax.sent[i].0 - ax.sent[i - 1].0;
            assert!(gap >= cfg.ax12_status_timeout_us as u64, "gap {gap}");
        }
    }
    assert_eq!(board.stats().ax12_retries, cfg.ax12_retries as u32);
    assert_eq!(board.stats().ax12_failures, 1);
    assert_eq!(board.queued_reports(), 1);
    let answer = poll_board(&mut board, 8, T0 + 40_000);
    let status = ServoStatus {
        servo: bus_protocol::GlobalServoId::new(17).unwrap(),
        fault: ServoFault::NoResponse,
        device_error: 0,
        position: 0,
    };
    assert_eq!(answer, [status.into(), NothingToSend {}.into()]);
    assert_eq!(
        poll_board(&mut board, 8, T0 + 50_000),
        [NothingToSend {}.into()]
    );

    // The servo comes back: the next move succeeds and a recovery report is queued.
    ax.silent = 0;
    let m = MoveServos::new(1000, &[(17, 600, 0)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0 + 60_000,
    );
    run(
        &mut board,
        &mut pwm,
        &mut ax,
        T0 + 61_000,
        T0 + 70_000,
        1000,
    );
    assert_eq!(ax.reg16(7, addr::GOAL_POSITION), 600);
    match poll_board(&mut board, 8, T0 + 80_000).as_slice() {
        [Message::ServoStatus(s), Message::NothingToSend(_)] => {
            assert_eq!(s.fault, ServoFault::Ok);
            assert_eq!(s.position, 100);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_checksum_status_is_retried() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    ax.corrupt = 1;
    let m = MoveServos::new(1000, &[(17, 512, 200)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    assert_eq!(ax.sent.len(), 3, "READ, READ again, WRITE");
    assert_read_position(&ax.sent[0].1, 7);
    assert_read_position(&ax.sent[1].1, 7);
    assert_eq!(write_of(&ax.sent[2].1).0, addr::GOAL_POSITION);
    assert_eq!(board.stats().ax12_retries, 1);
    assert_eq!(board.stats().ax12_failures, 0);
    assert_eq!(board.queued_reports(), 0);
}

#[test]
fn persistent_bad_checksum_and_wrong_id_are_reported() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    ax.corrupt = u32::MAX;
    let m = MoveServos::new(1000, &[(17, 512, 200)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    assert_eq!(ax.sent.len(), 3);
    match poll_board(&mut board, 1, T0 + 20_000).as_slice() {
        [Message::ServoStatus(s)] => assert_eq!(s.fault, ServoFault::BadChecksum),
        other => panic!("{other:?}"),
    }

    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    ax.wrong_id = Some(6);
    let m = MoveServos::new(1000, &[(17, 512, 200)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    assert_eq!(ax.sent.len(), 3, "wrong ID retried once, then WRITE");
    assert_eq!(board.stats().ax12_retries, 1);
}

#[test]
fn device_error_bits_reported_without_retry() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    // The emulated servo's own condition: too hot (above its temperature limit, 80 °C).
    ax.bus.servo_mut(7).unwrap().set_temperature_c(90);
    let m = MoveServos::new(1000, &[(17, 512, 200)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    assert_eq!(ax.sent.len(), 1, "no retry, move abandoned");
    match poll_board(&mut board, 8, T0 + 20_000).as_slice() {
        [Message::ServoStatus(s), Message::NothingToSend(_)] => {
            assert_eq!(s.fault, ServoFault::DeviceError);
            assert_eq!(s.device_error, ErrorFlags::OVERHEATING.bits());
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn poll_nothing_to_send_and_addressing() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    assert_eq!(poll_board(&mut board, 8, T0), [NothingToSend {}.into()]);
    // question_end only on the last byte of the question.
    let q = poll_frame(mf(1), 1);
    for (i, &b) in q.iter().enumerate() {
        let o = board.on_bus_byte(b, T0 + 1000);
        assert_eq!(o.question_end, i == q.len() - 1);
        assert_eq!(o.answer.is_some(), i == q.len() - 1);
    }
    // Polls for other boards, broadcast polls, frames from non-IA sources: no answer.
    for frame in [
        poll_frame(mf(2), 8),
        poll_frame(Address::POWER, 8),
        poll_frame(Address::BROADCAST, 8),
        bytes_of(mf(2), mf(1), Poll { budget: 8 }),
    ] {
        assert!(feed(&mut board, &frame, T0 + 2000).is_empty());
    }
    assert_eq!(board.stats().bus.polls_answered, 2);
    assert_eq!(board.stats().bus.frames_ignored, 3);
}

#[test]
fn moves_for_other_boards_are_ignored() {
    let mut board = MfBoard::new(mf(2), MfConfig::default());
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100), (8, 100)]));
    feed(&mut board, &seed_frame(), T0);
    // Unicast to board 1 (with board 2's servo): not for us.
    let m = MoveServos::new(1000, &[(22, 12000, 0)]).unwrap();
    assert!(feed(&mut board, &bytes_of(Address::IA, mf(1), m), T0).is_empty());
    run(
        &mut board,
        &mut pwm,
        &mut ax,
        T0 + 1000,
        T0 + 1_100_000,
        10_000,
    );
    assert!(pwm.calls.is_empty());
    assert!(ax.sent.is_empty());
    assert_eq!(board.stats().moves, 0);
}

#[test]
fn unfitted_and_out_of_range_servos_are_refused() {
    // Board 1 without servo 12: the broadcast seed queues a Nack, servo 17 still moves.
    let mut board = MfBoard::new(mf(1), MfConfig::with_servos(&[0, 1, 7]));
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 100)]));
    feed(&mut board, &seed_frame(), T0);
    run(&mut board, &mut pwm, &mut ax, T0 + 1000, T0 + 10_000, 1000);
    assert!(pwm.calls.is_empty());
    assert_eq!(ax.packets_to(7).len(), 2);
    let nack = |error| -> Message {
        Nack {
            instruction: bus_protocol::Instruction::MoveServos.code(),
            error,
        }
        .into()
    };
    assert_eq!(
        poll_board(&mut board, 8, T0 + 20_000),
        [nack(NackCode::InvalidServo), NothingToSend {}.into()]
    );

    // Unicast: answered at once; out-of-range PWM pulse and AX-12 goal.
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    for (entry, code) in [
        ((12, 4999, 0), Some(NackCode::OutOfRange)),
        ((17, 1024, 0), Some(NackCode::OutOfRange)),
        ((12, 25000, 0), None),
    ] {
        let m = MoveServos::new(1000, &[entry]).unwrap();
        let outs = feed(&mut board, &bytes_of(Address::IA, mf(1), m), T0);
        assert_eq!(outs.len(), 1);
        let frames = decode_all(outs[0].answer.as_ref().unwrap());
        let expected: Message = match code {
            Some(c) => nack(c),
            None => bus_protocol::Ack {
                instruction: bus_protocol::Instruction::MoveServos.code(),
            }
            .into(),
        };
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].message, expected);
        assert_eq!(frames[0].dst, Address::IA);
    }
    assert_eq!(board.queued_reports(), 0, "unicast refusals are not queued");
    // Unimplemented unicast order: Nack NotSupported; broadcast: silence.
    let set_outputs = bus_protocol::SetOutputs { mask: 1, values: 1 };
    let outs = feed(&mut board, &bytes_of(Address::IA, mf(1), set_outputs), T0);
    assert_eq!(
        decode_all(outs[0].answer.as_ref().unwrap())[0].message,
        Nack {
            instruction: bus_protocol::Instruction::SetOutputs.code(),
            error: NackCode::NotSupported
        }
        .into()
    );
    assert!(feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, set_outputs),
        T0
    )
    .is_empty());
}

#[test]
fn new_move_replaces_from_interpolated_pulse() {
    // Updates at every poll, so the test can look at any instant of the ramp.
    let config = MfConfig {
        pwm_update_us: 0,
        ..MfConfig::default()
    };
    let mut board = MfBoard::new(mf(1), config);
    let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[]));
    let m = MoveServos::new(1000, &[(12, 12546, 0), (13, 20000, 0)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0,
    );
    run(&mut board, &mut pwm, &mut ax, T0, T0 + 500_000, 1000);
    let half = board.pwm_output(2);
    assert_eq!(half as u32, (15000 + 12546) / 2);
    let m = MoveServos::new(1000, &[(12, 20000, 0)]).unwrap();
    feed(
        &mut board,
        &bytes_of(Address::IA, Address::BROADCAST, m),
        T0 + 500_000,
    );
    pwm.calls.clear();
    run(
        &mut board,
        &mut pwm,
        &mut ax,
        T0 + 501_000,
        T0 + 1_600_000,
        1000,
    );
    let ch2: Vec<_> = pwm.calls.iter().filter(|c| c.1 == 2).collect();
    assert!(ch2.windows(2).all(|w| w[1].2 > w[0].2), "now rising");
    assert!(
        ch2[0].2 > half && ch2[0].2 < half + 20,
        "continues from {half}"
    );
    let at_mid = ch2.iter().find(|c| c.0 == T0 + 1_000_000).unwrap();
    assert_eq!(at_mid.2 as u32, (half as u32 + 20000) / 2);
    assert_eq!(ch2.last().unwrap().0, T0 + 1_500_000);
    assert_eq!(ch2.last().unwrap().2, 20000);
    // Channel 3 kept its own move, ending at t0 + 1000 ms.
    let ch3_end = pwm.calls.iter().rfind(|c| c.1 == 3).unwrap();
    assert_eq!((ch3_end.0, ch3_end.2), (T0 + 1_000_000, 20000));
}

#[test]
fn poll_budget_and_queue_order() {
    let mut board = MfBoard::new(mf(1), MfConfig::with_servos(&[]));
    // Three refused broadcast moves: three Nacks queued.
    for _ in 0..3 {
        let m = MoveServos::new(1000, &[(12, 12000, 0)]).unwrap();
        feed(
            &mut board,
            &bytes_of(Address::IA, Address::BROADCAST, m),
            T0,
        );
    }
    assert_eq!(board.queued_reports(), 3);
    let a = poll_board(&mut board, 2, T0 + 1000);
    assert_eq!(a.len(), 2, "budget used: no NothingToSend");
    assert!(a.iter().all(|m| matches!(m, Message::Nack(_))));
    let a = poll_board(&mut board, 2, T0 + 2000);
    assert!(matches!(
        a.as_slice(),
        [Message::Nack(_), Message::NothingToSend(_)]
    ));
    // Queue overflow: dropped and counted, never panics.
    for _ in 0..(REPORT_QUEUE + 3) {
        let m = MoveServos::new(1000, &[(12, 12000, 0)]).unwrap();
        feed(
            &mut board,
            &bytes_of(Address::IA, Address::BROADCAST, m),
            T0,
        );
    }
    assert_eq!(board.queued_reports(), REPORT_QUEUE);
    assert_eq!(board.stats().bus.reports_dropped, 3);
    let a = poll_board(&mut board, 8, T0 + 3000);
    assert_eq!(a.len(), 8);
}

#[test]
fn broken_frames_are_discarded_silently() {
    let mut board = MfBoard::new(mf(1), MfConfig::default());
    let mut q = poll_frame(mf(1), 8);
    let last = q.len() - 1;
    q[last] ^= 1;
    assert!(feed(&mut board, &q, T0).is_empty());
    assert_eq!(board.stats().bus.bad_crc, 1);
    let q = poll_frame(mf(1), 8);
    assert!(feed(&mut board, &q[..q.len() - 2], T0).is_empty());
    assert!(board.on_bus_idle(T0 + 100).answer.is_none());
    assert_eq!(board.stats().bus.truncated, 1);
    // Garbage then a good poll: the decoder resynchronises and the poll is answered.
    let mut bytes = std::vec![0xA5, 0x00, 0x13, 0xFF];
    bytes.extend(poll_frame(mf(1), 8));
    let outs = feed(&mut board, &bytes, T0 + 1000);
    assert_eq!(outs.iter().filter(|o| o.answer.is_some()).count(), 1);
    assert_eq!(board.stats().bus.frames_bad(), 2);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Garbage (with real frames mixed in) on the bus and on the AX-12 port never panics,
    /// answers only on whole frames, and every answer decodes to frames for the IA.
    #[test]
    fn garbage_never_panics(
        chunks in prop::collection::vec(
            prop_oneof![
                prop::collection::vec(any::<u8>(), 0..64),
                Just(poll_frame(Address::multi_function(1).unwrap(), 8)),
                Just(seed_frame()),
            ],
            0..12,
        ),
        ax_garbage in prop::collection::vec(any::<u8>(), 0..64),
        idle_every in 1usize..200,
    ) {
        let mut board = MfBoard::new(mf(1), MfConfig::default());
        let (mut pwm, mut ax) = (FakePwm::default(), EmuAx12::with(&[(7, 3)]));
        ax.rx.extend(&ax_garbage);
        let mut now = T0;
        for (i, b) in chunks.concat().into_iter().enumerate() {
            now += 10;
            let o = board.on_bus_byte(b, now);
            if i % idle_every == 0 {
                let _ = board.on_bus_idle(now);
            }
            if let Some(a) = o.answer {
                prop_assert!(o.question_end);
                for f in decode_all(&a) {
                    prop_assert_eq!(f.dst, Address::IA);
                }
            }
            if i % 100 == 0 {
                board.poll(now, &mut pwm, &mut ax);
                ax.rx.extend(&ax_garbage);
            }
        }
        run(&mut board, &mut pwm, &mut ax, now, now + 50_000, 1000);
        for &(_, ch, p) in &pwm.calls {
            prop_assert!(ch < 6);
            prop_assert!((5000..=25000).contains(&p));
        }
    }
}

#[test]
fn idle_check_truncates_only_after_the_configured_silence() {
    let config = MfConfig {
        bus_idle_timeout_us: 2_000,
        ..MfConfig::default()
    };
    let mut board = MfBoard::new(mf(1), config);
    let poll = poll_frame(mf(1), 1);
    let (head, tail) = poll.split_at(4);
    for (i, &b) in head.iter().enumerate() {
        assert!(board.on_bus_byte(b, T0 + i as u64).answer.is_none());
    }
    // A gap shorter than the timeout (checked twice): the frame survives and is answered.
    assert!(board.check_bus_idle(T0 + 1_000).answer.is_none());
    assert!(board.check_bus_idle(T0 + 1_990).answer.is_none());
    let mut answered = false;
    for &b in tail {
        answered |= board.on_bus_byte(b, T0 + 1_995).answer.is_some();
    }
    assert!(answered, "the poll split by a 2 ms gap is still answered");
    assert_eq!(board.stats().bus.truncated, 0);

    // The same split with a longer gap: the head is discarded, the tail alone is garbage.
    let t1 = T0 + 10_000;
    for &b in head {
        board.on_bus_byte(b, t1);
    }
    let _ = board.check_bus_idle(t1 + 2_000);
    let _ = board.check_bus_idle(t1 + 3_000); // once per silence
    let mut answered = false;
    for &b in tail {
        answered |= board.on_bus_byte(b, t1 + 3_000).answer.is_some();
    }
    assert!(!answered);
    assert_eq!(board.stats().bus.truncated, 1);
    // And the bus recovers: the next whole poll is answered.
    assert_eq!(
        poll_board(&mut board, 1, t1 + 20_000),
        [NothingToSend {}.into()]
    );
}
