//! Host tests of the power board: the bus slave, the e-stop latch, the reports, the battery.

use std::vec::Vec;

use bus_protocol::{
    Ack, Address, BatteryReport, Decoder, EstopState, Goto, Instruction, Message, Nack, NackCode,
    NothingToSend, Poll, SetPower,
};
use proptest::prelude::*;

use super::*;
use crate::test_util::bytes_of;

const FULL: u16 = 4095;

/// What the board reads for the 16.8 V the tests put on the pin (one ADC count is 6.18 mV).
fn v0() -> u16 {
    let c = BatteryConfig::DEFAULT;
    let v = c.millivolts(c.counts_for(16_800));
    assert_eq!(v, 16_799);
    v
}

fn board() -> PowerBoard {
    let mut b = PowerBoard::new(PowerConfig::DEFAULT);
    // 16.8 V on the pin at t = 0; its first report taken.
    b.on_battery_adc(BatteryConfig::DEFAULT.counts_for(16_800), 0);
    assert_eq!(b.queued_reports(), 1);
    assert_eq!(
        poll(&mut b, 0),
        [
            battery(v0(), EstopState::Released, true),
            Message::NothingToSend(NothingToSend {})
        ]
    );
    b
}

#[test]
fn nothing_is_reported_before_the_battery_was_read() {
    let mut b = PowerBoard::new(PowerConfig::DEFAULT);
    let _ = b.tick(0);
    b.on_estop(true, 10);
    assert_eq!(b.queued_reports(), 0, "the voltage is not known yet");
    assert_eq!(b.voltage_mv(), None);
    assert_eq!(
        poll(&mut b, 100),
        [Message::NothingToSend(NothingToSend {})]
    );
}

/// The messages of the answer to the last byte of `bytes`, fed at `now`.
fn ask(board: &mut PowerBoard, msg: impl Into<Message>, dst: Address, now: u64) -> Vec<Message> {
    let bytes = bytes_of(Address::IA, dst, msg);
    let mut answers = Vec::new();
    for (i, &b) in bytes.iter().enumerate() {
        let out = board.on_bus_byte(b, now);
        let last = i + 1 == bytes.len();
        assert!(
            out.answer.is_none() || last,
            "an answer before the last byte ({i})"
        );
        if let Some(a) = out.answer {
            let mut dec = Decoder::new();
            for f in dec.events(&a) {
                let f = f.unwrap();
                assert_eq!((f.src, f.dst), (Address::POWER, Address::IA));
                answers.push(f.message);
            }
        }
    }
    answers
}

fn poll(board: &mut PowerBoard, now: u64) -> Vec<Message> {
    ask(board, Poll { budget: 8 }, Address::POWER, now)
}

fn battery(voltage_mv: u16, estop: EstopState, power_on: bool) -> Message {
    Message::BatteryReport(BatteryReport {
        voltage_mv,
        estop,
        power_on,
    })
}

#[test]
fn divider_and_calibration_give_millivolts() {
    let c = BatteryConfig::DEFAULT;
    assert_eq!(c.millivolts(0), 0);
    // Full scale: 3.3 V × 115 / 15 = 25.3 V.
    assert_eq!(c.millivolts(FULL), 25_300);
    // Half scale, rounded to the mV: 1650.4 mV on the pin × 115/15.
    assert_eq!(c.millivolts(2048), 12_653);
    let cal = BatteryConfig {
        cal_gain_ppm: 1_010_000,
        cal_offset_mv: -50,
        ..c
    };
    assert_eq!(cal.millivolts(FULL), 25_503);
    // Above full scale the reading saturates; an offset never goes below 0.
    assert_eq!(c.millivolts(u16::MAX), 25_300);
    let neg = BatteryConfig {
        cal_offset_mv: -100_000,
        ..c
    };
    assert_eq!(neg.millivolts(100), 0);
}

proptest! {
    #[test]
    fn counts_for_inverts_millivolts_within_one_count(mv in 0u32..25_300) {
        let c = BatteryConfig::DEFAULT;
        let back = c.millivolts(c.counts_for(mv));
        // One count is 6.18 mV: the round trip is within half of it.
        prop_assert!((i64::from(back) - i64::from(mv)).abs() <= 4, "{mv} → {back}");
    }
}

#[test]
fn low_battery_alarm_has_hysteresis() {
    let c = BatteryConfig::DEFAULT;
    let mut b = board();
    let at = |b: &mut PowerBoard, mv| b.on_battery_adc(c.counts_for(mv), 0).low_battery;
    assert!(
        !at(&mut b, 15_000),
        "between the thresholds, from above: off"
    );
    assert!(at(&mut b, 14_700), "below low_on");
    assert!(
        at(&mut b, 15_000),
        "between the thresholds, from below: still on"
    );
    assert!(at(&mut b, 15_250));
    assert!(!at(&mut b, 15_400), "above low_off");
    // Each change was reported, with the reading that made it: on, then off.
    assert_eq!(
        poll(&mut b, 1_000),
        [
            battery(14_698, EstopState::Released, true),
            battery(15_402, EstopState::Released, true),
            Message::NothingToSend(NothingToSend {}),
        ]
    );
}

#[test]
fn power_is_on_at_boot_and_estop_cuts_it_at_once_and_latches() {
    let mut b = board();
    assert!(b.outputs().mosfet_on);
    let out = b.on_estop(true, 5_000);
    assert!(!out.mosfet_on, "the press cuts the MOSFET in the same call");
    // Released: stays off until the IA asks.
    assert!(!b.on_estop(false, 9_000).mosfet_on);
    assert_eq!(
        poll(&mut b, 10_000),
        [
            battery(v0(), EstopState::Pressed, false),
            battery(v0(), EstopState::Released, false),
            Message::NothingToSend(NothingToSend {}),
        ]
    );
    let ack = Message::Ack(Ack {
        instruction: Instruction::SetPower.code(),
    });
    assert_eq!(
        ask(&mut b, SetPower { on: true }, Address::POWER, 11_000),
        [ack]
    );
    assert!(b.outputs().mosfet_on);
    assert_eq!(b.stats().estop_presses, 1);
}

#[test]
fn set_power_on_is_refused_busy_while_the_estop_is_pressed() {
    let mut b = board();
    b.on_estop(true, 0);
    let busy = Message::Nack(Nack {
        instruction: Instruction::SetPower.code(),
        error: NackCode::Busy,
    });
    assert_eq!(
        ask(&mut b, SetPower { on: true }, Address::POWER, 1_000),
        [busy]
    );
    assert!(!b.outputs().mosfet_on);
    // Off is always accepted.
    let ack = Message::Ack(Ack {
        instruction: Instruction::SetPower.code(),
    });
    assert_eq!(
        ask(&mut b, SetPower { on: false }, Address::POWER, 2_000),
        [ack]
    );
    assert_eq!(b.stats().refused_power_on, 1);
}

#[test]
fn periodic_reports_only_when_the_queue_is_empty() {
    let mut b = board();
    // The first tick reports; then one per period while nobody polls: the queue holds one.
    for t in (0..=1_000_000).step_by(1_000) {
        let _ = b.tick(t);
    }
    assert_eq!(b.queued_reports(), 1);
    assert_eq!(
        poll(&mut b, 1_000_000),
        [
            battery(v0(), EstopState::Released, true),
            Message::NothingToSend(NothingToSend {})
        ]
    );
    let _ = b.tick(1_050_000);
    assert_eq!(b.queued_reports(), 0, "not yet a period since the last one");
    let _ = b.tick(1_100_000);
    assert_eq!(b.queued_reports(), 1);
}

#[test]
fn other_orders_are_not_supported_and_broadcasts_never_answered() {
    let mut b = board();
    let goto = Goto {
        x_mm: 100,
        y_mm: 200,
    };
    assert!(
        ask(&mut b, goto, Address::POWER, 0).is_empty(),
        "Goto is not for a power board: the IA may not send it there, so no answer"
    );
    assert!(ask(&mut b, Poll { budget: 1 }, Address::BROADCAST, 0).is_empty());
    assert!(ask(&mut b, SetPower { on: false }, Address::BROADCAST, 0).is_empty());
    assert!(
        b.outputs().mosfet_on,
        "a broadcast SetPower is not an order"
    );
    // For another board: ignored.
    let other = Address::multi_function(1).unwrap();
    assert!(ask(&mut b, Poll { budget: 1 }, other, 0).is_empty());
    assert_eq!(b.stats().bus.frames_ignored, 1);
}

#[test]
fn a_partial_frame_is_dropped_after_the_idle_timeout() {
    let mut b = board();
    let bytes = bytes_of(Address::IA, Address::POWER, Poll { budget: 1 });
    for &x in &bytes[..4] {
        let _ = b.on_bus_byte(x, 100);
    }
    let _ = b.tick(100 + u64::from(PowerConfig::DEFAULT.bus_idle_timeout_us));
    assert_eq!(b.stats().bus.truncated, 1);
    // The next whole poll is answered.
    assert!(!poll(&mut b, 1_000).is_empty());
}
