//! AX-12 emulator against the dynamixel crate's own codec.

use dynamixel::units::move_time_ms;
use dynamixel::{
    addr, default_image, moving_speed_for, Command, DecodeError, ErrorFlags, InstructionPacket,
    StatusDecoder, StatusPacket, BROADCAST_ID, MAX_PACKET,
};
use emulators::ax12::{Ax12, Ax12Bus, Fault};
use proptest::prelude::*;

/// Default return delay: 250 × 2 µs.
const DELAY: u64 = 500;

fn enc(p: &InstructionPacket) -> Vec<u8> {
    let mut b = [0u8; MAX_PACKET];
    let n = p.encode(&mut b).unwrap();
    b[..n].to_vec()
}

fn hv(d: &[u8]) -> heapless::Vec<u8, { dynamixel::MAX_WRITE_DATA }> {
    heapless::Vec::from_slice(d).unwrap()
}

fn reg_write(id: u8, address: u8, data: &[u8]) -> InstructionPacket {
    InstructionPacket {
        id,
        command: Command::RegWrite {
            address,
            data: hv(data),
        },
    }
}

fn bare(id: u8, command: Command) -> InstructionPacket {
    InstructionPacket { id, command }
}

fn write(id: u8, address: u8, data: &[u8]) -> InstructionPacket {
    InstructionPacket::write(id, address, data).unwrap()
}

fn statuses(bytes: &[u8]) -> Vec<Result<StatusPacket, DecodeError>> {
    let mut out = Vec::new();
    StatusDecoder::new().feed_all(bytes, |e| out.push(e));
    out
}

fn status(bytes: &[u8]) -> StatusPacket {
    let s = statuses(bytes);
    assert_eq!(
        s.len(),
        1,
        "expected exactly one status in {bytes:02X?}: {s:?}"
    );
    s.into_iter().next().unwrap().unwrap()
}

/// Sends `p` at `t`, returns the reply due by `t + DELAY`.
fn exchange(bus: &mut Ax12Bus, p: &InstructionPacket, t: u64) -> Vec<u8> {
    bus.on_bytes(&enc(p), t);
    bus.poll(t + DELAY)
}

fn ask(bus: &mut Ax12Bus, p: &InstructionPacket, t: u64) -> StatusPacket {
    status(&exchange(bus, p, t))
}

fn read_u16(bus: &mut Ax12Bus, id: u8, address: u8, t: u64) -> u16 {
    let s = ask(bus, &InstructionPacket::read(id, address, 2), t);
    assert!(s.error.is_empty(), "{s}");
    s.param_u16(0).unwrap()
}

#[test]
fn ping_answers_after_return_delay() {
    let mut bus = Ax12Bus::with_ids(&[6, 7]);
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 1_000);
    assert!(bus.poll(1_000).is_empty());
    assert!(bus.poll(1_000 + DELAY - 1).is_empty());
    assert_eq!(bus.next_reply_due(), Some(1_000 + DELAY));
    let s = status(&bus.poll(1_000 + DELAY));
    assert_eq!(s, StatusPacket::new(7, ErrorFlags::NONE));
    assert!(bus.poll(10_000).is_empty(), "one reply only");
    // Absent ID: no reply.
    assert!(exchange(&mut bus, &InstructionPacket::ping(8), 20_000).is_empty());
}

#[test]
fn return_delay_register_respected() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let s = ask(&mut bus, &write(7, addr::RETURN_DELAY_TIME, &[10]), 0);
    assert!(s.error.is_empty());
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 10_000);
    assert!(bus.poll(10_019).is_empty());
    assert_eq!(status(&bus.poll(10_020)).id, 7);
    ask(&mut bus, &write(7, addr::RETURN_DELAY_TIME, &[0]), 20_000);
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 30_000);
    assert_eq!(status(&bus.poll(30_000)).id, 7, "delay 0 = immediate");
}

#[test]
fn read_any_range_and_bounds() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::MODEL_NUMBER, 2),
        0,
    );
    assert_eq!((s.error, s.param_u16(0)), (ErrorFlags::NONE, Some(12)));
    let s = ask(&mut bus, &InstructionPacket::read(7, 0, 50), 10_000);
    assert_eq!(&s.params[..], &bus.servo(7).unwrap().table()[..]);
    assert_eq!(s.params[addr::ID as usize], 7);
    assert_eq!(s.params[addr::PRESENT_VOLTAGE as usize], 120);
    assert_eq!(s.params[addr::FIRMWARE_VERSION as usize], 24);
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::PRESENT_POSITION, 2),
        20_000,
    );
    assert_eq!(s.param_u16(0), Some(512));
    // Past the table, and zero length.
    for (a, l) in [(49u8, 2u8), (50, 1), (0, 51), (200, 1), (10, 0)] {
        let s = ask(
            &mut bus,
            &InstructionPacket::read(7, a, l),
            30_000 + a as u64 * 1000,
        );
        assert!(s.error.contains(ErrorFlags::RANGE), "@{a} len {l}: {s}");
        assert!(s.params.is_empty());
    }
}

#[test]
fn power_up_table_is_the_factory_table() {
    let servo = Ax12::with_position(9, 300);
    let mut expected = default_image();
    expected[addr::ID as usize] = 9;
    assert_eq!(&servo.table()[..24], &expected[..24], "EEPROM area");
    assert_eq!(servo.register(addr::PRESENT_POSITION), Some(300));
    assert_eq!(servo.register(addr::GOAL_POSITION), Some(300));
    assert_eq!(servo.register(addr::TORQUE_LIMIT), Some(1023));
    assert_eq!(servo.register(addr::PUNCH), Some(32));
    assert_eq!(servo.register(addr::TORQUE_ENABLE), Some(0));
    assert_eq!(servo.register(10), None, "reserved");
}

#[test]
fn write_access_and_range_errors() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let before = *bus.servo(7).unwrap().table();
    let cases: &[(u8, &[u8], ErrorFlags)] = &[
        (addr::PRESENT_POSITION, &[0, 1], ErrorFlags::INSTRUCTION),
        (addr::MODEL_NUMBER, &[1], ErrorFlags::INSTRUCTION),
        (addr::MOVING, &[1], ErrorFlags::INSTRUCTION),
        // Reserved byte 10 inside an otherwise writable range.
        (
            addr::CW_ANGLE_LIMIT,
            &[0, 0, 0xFF, 0x03, 0],
            ErrorFlags::INSTRUCTION,
        ),
        // Goal then a read-only byte: nothing written at all.
        (addr::TORQUE_LIMIT, &[0, 1, 0], ErrorFlags::INSTRUCTION),
        (49, &[1, 2], ErrorFlags::RANGE),
        (60, &[1], ErrorFlags::RANGE),
        (addr::GOAL_POSITION, &[0x00, 0x04], ErrorFlags::RANGE),
        (addr::ID, &[0xFE], ErrorFlags::RANGE),
        (addr::STATUS_RETURN_LEVEL, &[3], ErrorFlags::RANGE),
        (addr::TORQUE_ENABLE, &[2], ErrorFlags::RANGE),
    ];
    for (i, (a, d, e)) in cases.iter().enumerate() {
        let s = ask(&mut bus, &write(7, *a, d), i as u64 * 10_000);
        assert_eq!(s.error, *e, "WRITE @{a} {d:?}");
        let s = ask(&mut bus, &reg_write(7, *a, d), i as u64 * 10_000 + 5_000);
        assert_eq!(s.error, *e, "REG_WRITE @{a} {d:?}");
    }
    assert_eq!(bus.servo(7).unwrap().table(), &before, "nothing written");
}

#[test]
fn write_goal_enables_torque_and_moves() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let s = ask(
        &mut bus,
        &write(7, addr::GOAL_POSITION, &700u16.to_le_bytes()),
        0,
    );
    assert_eq!(s, StatusPacket::new(7, ErrorFlags::NONE));
    let st = bus.servo(7).unwrap().state();
    assert!(st.torque_enabled && st.moving);
    assert_eq!(st.goal_position, 700);
    bus.step(2_000_000);
    let st = bus.servo(7).unwrap().state();
    assert_eq!((st.present_position, st.moving, st.speed), (700, false, 0));
    assert_eq!(
        read_u16(&mut bus, 7, addr::PRESENT_POSITION, 3_000_000),
        700
    );
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::MOVING, 1),
        3_100_000,
    );
    assert_eq!(&s.params[..], &[0]);
}

#[test]
fn low_byte_only_write_keeps_high_byte() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    // Goal 512 = 00 02; writing the low byte 0x10 gives 0x210 = 528.
    assert!(ask(&mut bus, &write(7, addr::GOAL_POSITION, &[0x10]), 0)
        .error
        .is_empty());
    assert_eq!(bus.servo(7).unwrap().state().goal_position, 0x210);
}

#[test]
fn reg_write_then_action() {
    let mut bus = Ax12Bus::with_ids(&[6, 7]);
    for id in [6, 7] {
        let s = ask(
            &mut bus,
            &reg_write(id, addr::GOAL_POSITION, &300u16.to_le_bytes()),
            id as u64 * 1000,
        );
        assert_eq!(s, StatusPacket::new(id, ErrorFlags::NONE));
    }
    for st in bus.servos() {
        assert_eq!((st.goal_position, st.torque_enabled), (512, false));
    }
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::REGISTERED, 1),
        10_000,
    );
    assert_eq!(&s.params[..], &[1]);
    // Broadcast ACTION: executed by both, answered by none.
    assert!(exchange(&mut bus, &bare(BROADCAST_ID, Command::Action), 20_000).is_empty());
    for st in bus.servos() {
        assert_eq!(
            (st.goal_position, st.torque_enabled, st.moving),
            (300, true, true)
        );
    }
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::REGISTERED, 1),
        30_000,
    );
    assert_eq!(&s.params[..], &[0]);
    // ACTION with nothing registered.
    let s = ask(&mut bus, &bare(7, Command::Action), 40_000);
    assert_eq!(s.error, ErrorFlags::INSTRUCTION);
}

#[test]
fn reset_restores_factory_table_and_id_1() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    ask(&mut bus, &write(7, addr::CW_ANGLE_LIMIT, &[100, 0]), 0);
    ask(&mut bus, &write(7, addr::GOAL_POSITION, &[0, 3]), 10_000);
    bus.step(200_000);
    let moved = bus.servo(7).unwrap().state().present_position;
    assert!(moved > 512);
    let s = ask(&mut bus, &bare(7, Command::Reset), 300_000);
    assert_eq!(
        s,
        StatusPacket::new(7, ErrorFlags::NONE),
        "answered with the old ID"
    );
    assert!(bus.servo(7).is_none());
    let servo = bus.servo(1).unwrap();
    let def = default_image();
    assert_eq!(&servo.table()[..24], &def[..24], "EEPROM back to factory");
    let st = servo.state();
    assert_eq!(st.id, 1);
    assert!(!st.torque_enabled && !st.moving);
    assert_eq!(st.present_position, moved, "physical position kept");
    assert_eq!(st.goal_position, moved, "goal = present: no jump");
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(1), 400_000).id, 1);
}

#[test]
fn sync_write_no_reply() {
    let mut bus = Ax12Bus::with_ids(&[6, 7, 8]);
    let e6 = [0x00, 0x01, 0x64, 0x00]; // goal 256, speed 100
    let e7 = [0x00, 0x03, 0x00, 0x00]; // goal 768, speed 0 (max)
    let p = InstructionPacket::sync_write(addr::GOAL_POSITION, 4, &[(6, &e6), (7, &e7)]).unwrap();
    bus.on_bytes(&enc(&p), 0);
    assert!(bus.poll(1_000_000).is_empty());
    let s = bus.servo(6).unwrap().state();
    assert_eq!((s.goal_position, s.torque_enabled), (256, true));
    assert_eq!(
        bus.servo(6).unwrap().register(addr::MOVING_SPEED),
        Some(100)
    );
    assert_eq!(bus.servo(7).unwrap().state().goal_position, 768);
    assert_eq!(bus.servo(8).unwrap().state().goal_position, 512);
    assert!(!bus.servo(8).unwrap().state().torque_enabled);
}

#[test]
fn status_return_levels_and_broadcast() {
    for level in 0u8..=2 {
        let mut bus = Ax12Bus::with_ids(&[7]);
        let r = exchange(&mut bus, &write(7, addr::STATUS_RETURN_LEVEL, &[level]), 0);
        // The WRITE's reply uses the level after the write.
        assert_eq!(r.is_empty(), level < 2, "level {level}: write reply");
        let ping = exchange(&mut bus, &InstructionPacket::ping(7), 10_000);
        assert_eq!(status(&ping).id, 7, "PING always answered");
        let read = exchange(&mut bus, &InstructionPacket::read(7, addr::ID, 1), 20_000);
        assert_eq!(read.is_empty(), level < 1, "level {level}: READ");
        if level >= 1 {
            assert_eq!(&status(&read).params[..], &[7]);
        }
        let w = exchange(&mut bus, &write(7, addr::LED, &[1]), 30_000);
        assert_eq!(w.is_empty(), level < 2, "level {level}: WRITE");
        assert_eq!(
            bus.servo(7).unwrap().register(addr::LED),
            Some(1),
            "executed anyway"
        );
        let rw = exchange(&mut bus, &reg_write(7, addr::LED, &[0]), 40_000);
        assert_eq!(rw.is_empty(), level < 2);
        let a = exchange(&mut bus, &bare(7, Command::Action), 50_000);
        assert_eq!(a.is_empty(), level < 2);
        assert_eq!(bus.servo(7).unwrap().register(addr::LED), Some(0));
        // Broadcast: executed, never answered.
        for p in [
            InstructionPacket::ping(BROADCAST_ID),
            InstructionPacket::read(BROADCAST_ID, 0, 2),
            write(BROADCAST_ID, addr::LED, &[1]),
        ] {
            assert!(exchange(&mut bus, &p, 60_000).is_empty(), "{p}");
        }
        assert_eq!(bus.servo(7).unwrap().register(addr::LED), Some(1));
    }
}

#[test]
fn angle_limits_clamp_and_flag() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let lim = [200u16.to_le_bytes(), 800u16.to_le_bytes()].concat();
    assert!(ask(&mut bus, &write(7, addr::CW_ANGLE_LIMIT, &lim), 0)
        .error
        .is_empty());
    let s = ask(
        &mut bus,
        &write(7, addr::GOAL_POSITION, &900u16.to_le_bytes()),
        10_000,
    );
    assert_eq!(s.error, ErrorFlags::ANGLE_LIMIT);
    assert_eq!(bus.servo(7).unwrap().state().goal_position, 800);
    let s = ask(
        &mut bus,
        &write(7, addr::GOAL_POSITION, &100u16.to_le_bytes()),
        20_000,
    );
    assert_eq!(s.error, ErrorFlags::ANGLE_LIMIT);
    assert_eq!(bus.servo(7).unwrap().state().goal_position, 200);
    let s = ask(
        &mut bus,
        &write(7, addr::GOAL_POSITION, &400u16.to_le_bytes()),
        30_000,
    );
    assert!(s.error.is_empty());
}

/// Steps `servo` every `dt` µs from `t0` until Moving falls; returns the arrival time.
fn run_until_stopped(servo: &mut Ax12, t0: u64, dt: u64) -> u64 {
    let mut t = t0;
    while servo.state().moving {
        t += dt;
        servo.step(t);
        assert!(t - t0 < 1_000_000_000, "never arrived");
    }
    t
}

fn start_move(servo: &mut Ax12, goal: u16, speed: u16, t: u64) {
    let data = [goal.to_le_bytes(), speed.to_le_bytes()].concat();
    servo.on_instruction(&write(servo.id(), addr::GOAL_POSITION, &data), t);
}

#[test]
fn move_takes_the_predicted_time() {
    for (from, to, speed) in [
        (0u16, 1023u16, 100u16),
        (0, 512, 226),
        (1023, 0, 1023),
        (512, 100, 37),
        (300, 310, 1),
        (0, 1023, 0),
    ] {
        let mut servo = Ax12::with_position(7, from);
        start_move(&mut servo, to, speed, 1_000);
        let arrived = run_until_stopped(&mut servo, 1_000, 1_000) - 1_000;
        let expected = move_time_ms(from, to, speed) as u64 * 1_000;
        assert!(
            arrived.abs_diff(expected) <= 1_000,
            "{from}->{to} at {speed}: {arrived} µs, expected {expected}"
        );
        let st = servo.state();
        assert_eq!((st.present_position, st.speed, st.load), (to, 0, 0));
    }
}

#[test]
fn speed_zero_is_max_speed() {
    let mut a = Ax12::with_position(7, 0);
    let mut b = Ax12::with_position(7, 0);
    start_move(&mut a, 1023, 0, 0);
    start_move(&mut b, 1023, 1023, 0);
    let ta = run_until_stopped(&mut a, 0, 100);
    let tb = run_until_stopped(&mut b, 0, 100);
    assert_eq!(ta, tb);
    // 1023 units = 300° at ≈ 113.55 rpm (681.3 °/s) ≈ 440 ms.
    assert!((439_000..=441_000).contains(&ta), "{ta}");
}

#[test]
fn present_speed_load_direction_and_midpoint() {
    let mut servo = Ax12::with_position(7, 800);
    start_move(&mut servo, 200, 300, 0);
    let total = move_time_ms(800, 200, 300) as u64 * 1_000;
    servo.step(total / 2);
    let st = servo.state();
    assert!(st.moving);
    assert!(
        st.present_position.abs_diff(500) <= 1,
        "{}",
        st.present_position
    );
    assert_eq!(st.speed, -300, "CW (decreasing) is negative");
    assert_eq!(
        st.load,
        -((300u32 * 256 / 1023) as i16),
        "load ∝ speed, same direction"
    );
    assert_eq!(servo.register(addr::PRESENT_SPEED), Some(0x400 | 300));
    servo.step(total);
    let st = servo.state();
    assert_eq!((st.present_position, st.moving, st.speed), (200, false, 0));
}

#[test]
fn torque_off_stops_and_moving_falls() {
    let mut servo = Ax12::with_position(7, 0);
    start_move(&mut servo, 1000, 100, 0);
    servo.step(500_000);
    let at = servo.state().present_position;
    assert!(at > 0 && at < 1000);
    servo.on_instruction(&write(7, addr::TORQUE_ENABLE, &[0]), 500_000);
    servo.step(5_000_000);
    let st = servo.state();
    assert_eq!(
        (st.present_position, st.moving, st.torque_enabled),
        (at, false, false)
    );
    // Torque back on: resumes toward the goal.
    servo.on_instruction(&write(7, addr::TORQUE_ENABLE, &[1]), 5_000_000);
    assert!(servo.state().moving);
    servo.step(60_000_000);
    assert_eq!(servo.state().present_position, 1000);
}

#[test]
fn low_torque_limit_saturates_speed() {
    let mut servo = Ax12::with_position(7, 0);
    servo.on_instruction(&write(7, addr::TORQUE_LIMIT, &64u16.to_le_bytes()), 0);
    start_move(&mut servo, 1023, 0, 0);
    servo.step(1_000);
    // 64 of the 256 torque units the top speed needs: a quarter of 1023.
    assert_eq!(servo.state().speed, 255);
    assert_eq!(servo.state().load, 64);
}

#[test]
fn overload_stalls_flags_and_shuts_down() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    bus.servo_mut(7).unwrap().set_external_load(1023);
    ask(&mut bus, &write(7, addr::GOAL_POSITION, &[0, 3]), 0);
    bus.step(100_000);
    let st = bus.servo(7).unwrap().state();
    assert_eq!(st.present_position, 512, "stalled");
    let s = ask(&mut bus, &InstructionPacket::ping(7), 200_000);
    assert!(s.error.contains(ErrorFlags::OVERLOAD), "{s}");
    // Alarm Shutdown (36) includes overload: Torque Limit set to 0.
    let s = ask(
        &mut bus,
        &InstructionPacket::read(7, addr::TORQUE_LIMIT, 2),
        300_000,
    );
    assert_eq!((s.error, s.param_u16(0)), (ErrorFlags::OVERLOAD, Some(0)));
    bus.servo_mut(7).unwrap().set_external_load(0);
    ask(
        &mut bus,
        &write(7, addr::TORQUE_LIMIT, &[0xFF, 0x03]),
        400_000,
    );
    let s = ask(&mut bus, &InstructionPacket::ping(7), 500_000);
    assert!(s.error.is_empty(), "{s}");
    bus.step(2_000_000);
    assert_eq!(bus.servo(7).unwrap().state().present_position, 768);
}

#[test]
fn voltage_and_temperature_conditions() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    assert_eq!(
        ask(
            &mut bus,
            &InstructionPacket::read(7, addr::PRESENT_VOLTAGE, 2),
            0
        )
        .params[..],
        [120, 25]
    );
    bus.servo_mut(7).unwrap().set_voltage_decivolts(50);
    let s = ask(&mut bus, &InstructionPacket::ping(7), 10_000);
    assert_eq!(s.error, ErrorFlags::INPUT_VOLTAGE);
    bus.servo_mut(7).unwrap().set_voltage_decivolts(120);
    bus.servo_mut(7).unwrap().set_temperature_c(80);
    let s = ask(&mut bus, &InstructionPacket::ping(7), 20_000);
    assert_eq!(s.error, ErrorFlags::OVERHEATING);
}

#[test]
fn wheel_mode_turns_endlessly() {
    let mut servo = Ax12::with_position(7, 1000);
    servo.on_instruction(&write(7, addr::CW_ANGLE_LIMIT, &[0, 0, 0, 0]), 0);
    servo.on_instruction(&write(7, addr::TORQUE_ENABLE, &[1]), 0);
    servo.on_instruction(&write(7, addr::MOVING_SPEED, &1023u16.to_le_bytes()), 0);
    assert!(servo.state().moving);
    // ≈ 2323 units/s: after 20 ms ≈ 46 units, wrapped past 1023.
    servo.step(20_000);
    let p = servo.state().present_position;
    assert!((40..=50).contains(&(p as i32 + 1024 - 1000)), "{p}");
    assert!(p < 100, "{p}");
    // Stop.
    servo.on_instruction(&write(7, addr::MOVING_SPEED, &[0, 0]), 20_000);
    assert!(!servo.state().moving);
}

#[test]
fn lock_protects_eeprom() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    assert!(ask(&mut bus, &write(7, addr::LOCK, &[1]), 0)
        .error
        .is_empty());
    let s = ask(&mut bus, &write(7, addr::RETURN_DELAY_TIME, &[1]), 10_000);
    assert_eq!(s.error, ErrorFlags::INSTRUCTION);
    ask(&mut bus, &write(7, addr::LOCK, &[0]), 20_000);
    assert_eq!(
        bus.servo(7).unwrap().register(addr::LOCK),
        Some(1),
        "stays locked"
    );
    assert!(ask(&mut bus, &write(7, addr::LED, &[1]), 30_000)
        .error
        .is_empty());
}

#[test]
fn id_change_readdresses() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let s = ask(&mut bus, &write(7, addr::ID, &[9]), 0);
    assert_eq!(s.id, 9, "the new ID answers");
    assert!(exchange(&mut bus, &InstructionPacket::ping(7), 10_000).is_empty());
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(9), 20_000).id, 9);
}

#[test]
fn bad_checksum_and_unknown_instruction_answered() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let mut p = enc(&InstructionPacket::ping(7));
    *p.last_mut().unwrap() ^= 0x55;
    bus.on_bytes(&p, 0);
    let s = status(&bus.poll(DELAY));
    assert_eq!(s, StatusPacket::new(7, ErrorFlags::CHECKSUM));
    assert!(matches!(
        bus.decode_errors(),
        [DecodeError::BadChecksum { .. }]
    ));
    // Undefined instruction 0x10, valid checksum.
    let mut raw = [0u8; 8];
    let n = dynamixel::encode_raw(7, 0x10, &[], &mut raw).unwrap();
    bus.on_bytes(&raw[..n], 10_000);
    let s = status(&bus.poll(10_000 + DELAY));
    assert_eq!(s.error, ErrorFlags::INSTRUCTION);
    // Bad checksum to another ID: silence.
    let mut p = enc(&InstructionPacket::ping(8));
    *p.last_mut().unwrap() ^= 1;
    bus.on_bytes(&p, 20_000);
    assert!(bus.poll(30_000).is_empty());
}

#[test]
fn packet_split_across_calls_and_idle_gap() {
    let mut bus = Ax12Bus::with_ids(&[7]);
    let p = enc(&InstructionPacket::read(7, addr::ID, 1));
    for (i, b) in p.iter().enumerate() {
        bus.on_bytes(&[*b], i as u64 * 10);
    }
    let end = (p.len() as u64 - 1) * 10;
    assert!(bus.poll(end + DELAY - 1).is_empty());
    assert_eq!(&status(&bus.poll(end + DELAY)).params[..], &[7]);
    // A truncated packet, silence, then a whole one: the whole one is answered.
    bus.on_bytes(&p[..4], 100_000);
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 200_000);
    assert_eq!(
        status(&bus.poll(200_000 + DELAY)),
        StatusPacket::new(7, ErrorFlags::NONE)
    );
    assert!(bus
        .decode_errors()
        .iter()
        .any(|e| matches!(e, DecodeError::Truncated { .. })));
}

#[test]
fn fault_injection() {
    let mut bus = Ax12Bus::with_ids(&[6, 7]);
    // Drop: executed, not answered, next one answered.
    bus.drop_next_reply(7);
    assert!(exchange(&mut bus, &write(7, addr::LED, &[1]), 0).is_empty());
    assert_eq!(bus.servo(7).unwrap().register(addr::LED), Some(1));
    assert_eq!(
        ask(&mut bus, &InstructionPacket::ping(6), 5_000).id,
        6,
        "other IDs unaffected"
    );
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(7), 10_000).id, 7);
    // Corrupt checksum.
    bus.corrupt_next_reply(7);
    let r = exchange(&mut bus, &InstructionPacket::ping(7), 20_000);
    assert_eq!(r.len(), 6);
    assert!(matches!(
        statuses(&r)[..],
        [Err(DecodeError::BadChecksum { .. })]
    ));
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(7), 30_000).id, 7);
    // Queued faults.
    bus.inject(7, Fault::DropReply);
    bus.inject(7, Fault::DropReply);
    assert!(exchange(&mut bus, &InstructionPacket::ping(7), 40_000).is_empty());
    assert!(exchange(&mut bus, &InstructionPacket::ping(7), 50_000).is_empty());
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(7), 60_000).id, 7);
    // Absent: neither answers nor executes nor moves; back again afterwards.
    bus.set_absent(7, true);
    assert!(exchange(&mut bus, &write(7, addr::GOAL_POSITION, &[0, 3]), 70_000).is_empty());
    bus.step(1_000_000);
    assert_eq!(bus.servo(7).unwrap().state().goal_position, 512);
    bus.set_absent(7, false);
    assert_eq!(ask(&mut bus, &InstructionPacket::ping(7), 2_000_000).id, 7);
    // Absent while a reply is pending: the reply is lost.
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 3_000_000);
    bus.set_absent(7, true);
    assert!(bus.poll(4_000_000).is_empty());
}

#[test]
fn seed_servo_17_move_arrives_in_time() {
    // Deplacement_Servo: servo 17 (board 1, AX-12 ID 7) to 512 in 1000 ms, from 0.
    let mut bus = Ax12Bus::new();
    bus.add(Ax12::with_position(7, 0));
    let speed = moving_speed_for(0, 512, 1000);
    assert_eq!(speed, 226);
    let data = [512u16.to_le_bytes(), speed.to_le_bytes()].concat();
    let p = InstructionPacket::sync_write(addr::GOAL_POSITION, 4, &[(7, &data)]).unwrap();
    bus.on_bytes(&enc(&p), 0);
    let mut t = 0;
    while bus.servo(7).unwrap().state().moving {
        t += 1_000;
        bus.step(t);
    }
    assert!((990_000..=1_000_000).contains(&t), "arrived at {t} µs");
    assert_eq!(bus.servo(7).unwrap().state().present_position, 512);
}

proptest! {
    #[test]
    fn arrival_within_one_step(from in 0u16..=1023, to in 0u16..=1023, speed in 0u16..=1023,
                               dt in 1u64..=20_000) {
        prop_assume!(from != to);
        // Keep the loop short: at most ~20 000 steps.
        let dt = dt.max(move_time_ms(from, to, speed) as u64 / 20);
        let mut servo = Ax12::with_position(7, from);
        start_move(&mut servo, to, speed, 0);
        let arrived = run_until_stopped(&mut servo, 0, dt);
        let expected = move_time_ms(from, to, speed) as u64 * 1_000;
        prop_assert!(arrived + dt + 1_000 > expected && arrived < expected + dt + 1_000,
            "{}->{} at {}: {} µs (step {}), expected {}", from, to, speed, arrived, dt, expected);
        prop_assert_eq!(servo.state().present_position, to);
    }

    #[test]
    fn step_granularity_does_not_matter(from in 0u16..=1023, to in 0u16..=1023,
                                        speed in 0u16..=1023, dt in 1u64..=50_000,
                                        at in 0u64..=3_000_000) {
        let dt = dt.max(at / 20_000);
        let mut fine = Ax12::with_position(7, from);
        let mut coarse = fine.clone();
        start_move(&mut fine, to, speed, 0);
        start_move(&mut coarse, to, speed, 0);
        let mut t = 0;
        while t + dt < at {
            t += dt;
            fine.step(t);
        }
        fine.step(at);
        coarse.step(at);
        prop_assert_eq!(fine.state(), coarse.state());
    }

    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut bus = Ax12Bus::with_ids(&[1, 7, 0xFD]);
        bus.on_bytes(&bytes, 0);
        bus.step(10_000);
        let out = bus.poll(1_000_000);
        for s in statuses(&out) {
            prop_assert!(s.is_ok());
        }
    }
}

#[test]
fn single_servo_poll_and_step() {
    let mut servo = Ax12::new(3);
    servo.on_instruction(&InstructionPacket::read(3, addr::ID, 1), 100);
    servo.on_instruction(&InstructionPacket::ping(4), 100);
    assert_eq!(servo.next_reply_due(), Some(100 + DELAY));
    assert_eq!(servo.poll(100 + DELAY - 1), None);
    let r = servo.poll(100 + DELAY).unwrap();
    assert_eq!(&status(&r).params[..], &[3]);
    assert_eq!(servo.poll(u64::MAX), None, "PING to ID 4 was not for it");
    // Time going backwards is "no time elapsed".
    start_move(&mut servo, 600, 0, 1_000);
    servo.step(500);
    assert_eq!(servo.state().present_position, 512);
}

#[test]
fn late_poll_returns_every_due_reply_in_order() {
    let mut bus = Ax12Bus::with_ids(&[6, 7]);
    ask(&mut bus, &write(6, addr::RETURN_DELAY_TIME, &[100]), 0); // 200 µs
    bus.on_bytes(&enc(&InstructionPacket::ping(7)), 10_000); // due 10 500
    bus.on_bytes(&enc(&InstructionPacket::ping(6)), 10_100); // due 10 300
    let out = bus.poll(20_000);
    let ids: Vec<u8> = statuses(&out).into_iter().map(|s| s.unwrap().id).collect();
    assert_eq!(ids, [6, 7]);
    assert_eq!(bus.instructions().len(), 3);
}
