use std::string::ToString;
use std::vec::Vec;

use proptest::prelude::*;

use crate::*;

fn arb_id() -> impl Strategy<Value = u8> {
    prop_oneof![0u8..=MAX_ID, Just(BROADCAST_ID)]
}

fn arb_data(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(any::<u8>(), 1..=max)
}

fn arb_instruction() -> impl Strategy<Value = InstructionPacket> {
    prop_oneof![
        arb_id().prop_map(InstructionPacket::ping),
        (arb_id(), any::<u8>(), any::<u8>()).prop_map(|(i, a, l)| InstructionPacket::read(i, a, l)),
        (arb_id(), any::<u8>(), arb_data(MAX_WRITE_DATA)).prop_map(|(id, address, d)| {
            InstructionPacket {
                id,
                command: Command::Write {
                    address,
                    data: heapless::Vec::from_slice(&d).unwrap(),
                },
            }
        }),
        (arb_id(), any::<u8>(), arb_data(MAX_WRITE_DATA)).prop_map(|(id, address, d)| {
            InstructionPacket {
                id,
                command: Command::RegWrite {
                    address,
                    data: heapless::Vec::from_slice(&d).unwrap(),
                },
            }
        }),
        arb_id().prop_map(|id| InstructionPacket {
            id,
            command: Command::Action
        }),
        arb_id().prop_map(|id| InstructionPacket {
            id,
            command: Command::Reset
        }),
        (any::<u8>(), 1u8..=8, 1usize..=6).prop_flat_map(|(address, l, n)| {
            proptest::collection::vec(
                (
                    0u8..=MAX_ID,
                    proptest::collection::vec(any::<u8>(), l as usize),
                ),
                n,
            )
            .prop_map(move |entries| {
                let e: Vec<(u8, &[u8])> = entries.iter().map(|(i, d)| (*i, &d[..])).collect();
                InstructionPacket::sync_write(address, l, &e).unwrap()
            })
        }),
    ]
}

fn arb_status() -> impl Strategy<Value = StatusPacket> {
    (
        0u8..=MAX_ID,
        any::<u8>(),
        proptest::collection::vec(any::<u8>(), 0..=MAX_PARAMS),
    )
        .prop_map(|(id, e, p)| {
            StatusPacket::with_params(id, ErrorFlags::from_bits_retain(e), &p).unwrap()
        })
}

fn enc_i(p: &InstructionPacket) -> Vec<u8> {
    let mut b = [0u8; MAX_PACKET];
    let n = p.encode(&mut b).unwrap();
    b[..n].to_vec()
}

fn enc_s(p: &StatusPacket) -> Vec<u8> {
    let mut b = [0u8; MAX_PACKET];
    let n = p.encode(&mut b).unwrap();
    b[..n].to_vec()
}

fn all_i(bytes: &[u8]) -> Vec<Result<InstructionPacket, DecodeError>> {
    let mut out = Vec::new();
    InstructionDecoder::new().feed_all(bytes, |e| out.push(e));
    out
}

fn all_s(bytes: &[u8]) -> Vec<Result<StatusPacket, DecodeError>> {
    let mut out = Vec::new();
    StatusDecoder::new().feed_all(bytes, |e| out.push(e));
    out
}

#[test]
fn every_instruction_is_generated() {
    // The round-trip strategy covers every instruction code.
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..500 {
        let p = arb_instruction().new_tree(&mut runner).unwrap().current();
        seen.insert(p.command.code() as u8);
    }
    assert_eq!(seen.len(), InstructionCode::ALL.len());
}

proptest! {
    #[test]
    fn instruction_round_trip(p in arb_instruction()) {
        let b = enc_i(&p);
        prop_assert_eq!(b[3] as usize, b.len() - 4);
        if let Command::SyncWrite { length, data, .. } = &p.command {
            let n = data.len() / (*length as usize + 1);
            prop_assert_eq!(b[3] as usize, (*length as usize + 1) * n + 4);
        }
        prop_assert_eq!(all_i(&b), std::vec![Ok(p)]);
    }

    #[test]
    fn status_round_trip(p in arb_status()) {
        let b = enc_s(&p);
        prop_assert_eq!(all_s(&b), std::vec![Ok(p)]);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(
        prop_oneof![Just(0xFFu8), any::<u8>()], 0..700)) {
        let _ = all_i(&bytes);
        let _ = all_s(&bytes);
    }

    // Garbage without a header byte right before a packet: always found.
    #[test]
    fn garbage_then_instruction_resyncs(
        garbage in proptest::collection::vec(0u8..0xFF, 0..300),
        p in arb_instruction(),
    ) {
        let mut input = garbage;
        input.extend_from_slice(&enc_i(&p));
        let ev = all_i(&input);
        prop_assert_eq!(ev.last(), Some(&Ok(p)), "{:?}", ev);
    }

    #[test]
    fn garbage_then_status_resyncs(
        garbage in proptest::collection::vec(0u8..0xFF, 0..300),
        p in arb_status(),
    ) {
        let mut input = garbage;
        input.extend_from_slice(&enc_s(&p));
        let ev = all_s(&input);
        prop_assert_eq!(ev.last(), Some(&Ok(p)), "{:?}", ev);
    }

    // Arbitrary garbage (with false headers), then the idle gap that precedes every packet on
    // a real bus: always found. (Without the gap, the 8-bit checksum lets a false header
    // swallow the packet with probability 1/256 per false header: a limit of protocol 1.0.)
    #[test]
    fn garbage_idle_then_packet_resyncs(
        garbage in proptest::collection::vec(prop_oneof![Just(0xFFu8), any::<u8>()], 0..300),
        p in arb_instruction(),
        s in arb_status(),
    ) {
        let mut d = InstructionDecoder::new();
        let mut ev = Vec::new();
        d.feed_all(&garbage, |e| ev.push(e));
        let mut last = None;
        d.feed_all(&enc_i(&p), |e| last = Some(e));
        prop_assert_eq!(last, Some(Ok(p)));
        let mut d = StatusDecoder::new();
        d.feed_all(&garbage, |_| ());
        let mut last = None;
        d.feed_all(&enc_s(&s), |e| last = Some(e));
        prop_assert_eq!(last, Some(Ok(s)));
    }
}

#[test]
fn manual_vectors() {
    // From the AX-12 manual: PING ID 1 → FF FF 01 02 01 FB; status FF FF 01 02 00 FC.
    assert_eq!(
        enc_i(&InstructionPacket::ping(1)),
        [0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB]
    );
    assert_eq!(
        enc_s(&StatusPacket::new(1, ErrorFlags::NONE)),
        [0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC]
    );
    // READ internal temperature of ID 1: FF FF 01 04 02 2B 01 CC.
    assert_eq!(
        enc_i(&InstructionPacket::read(1, 0x2B, 1)),
        [0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC]
    );
    // Status with temperature 32: FF FF 01 03 00 20 DB.
    assert_eq!(
        enc_s(&StatusPacket::with_params(1, ErrorFlags::NONE, &[0x20]).unwrap()),
        [0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB]
    );
    // Manual SYNC_WRITE example: 4 servos, goal position + speed.
    let p = InstructionPacket::sync_write(
        0x1E,
        4,
        &[
            (0, &[0x10, 0x00, 0x50, 0x01]),
            (1, &[0x20, 0x02, 0x60, 0x03]),
            (2, &[0x30, 0x00, 0x70, 0x01]),
            (3, &[0x20, 0x02, 0x80, 0x03]),
        ],
    )
    .unwrap();
    let b = enc_i(&p);
    assert_eq!(b[..6], [0xFF, 0xFF, 0xFE, 0x18, 0x83, 0x1E]);
    assert_eq!(*b.last().unwrap(), 0x12);
    assert_eq!(b[3], (4 + 1) * 4 + 4);
}

#[test]
fn expects_status_levels() {
    let ping = InstructionPacket::ping(3);
    let read = InstructionPacket::read(3, 36, 2);
    let write = InstructionPacket::write(3, 30, &[0, 2]).unwrap();
    assert!(ping.expects_status(0) && ping.expects_status(1) && ping.expects_status(2));
    assert!(!read.expects_status(0) && read.expects_status(1) && read.expects_status(2));
    assert!(!write.expects_status(0) && !write.expects_status(1) && write.expects_status(2));
    assert!(!InstructionPacket::ping(BROADCAST_ID).expects_status(2));
    let sw = InstructionPacket::sync_write(30, 2, &[(1, &[0, 2])]).unwrap();
    assert!(!sw.expects_status(2));
}

#[test]
fn error_bad_checksum() {
    let mut b = enc_i(&InstructionPacket::ping(1));
    *b.last_mut().unwrap() ^= 1;
    assert_eq!(
        all_i(&b),
        std::vec![Err(DecodeError::BadChecksum {
            computed: 0xFB,
            received: 0xFA
        })]
    );
}

#[test]
fn error_truncated() {
    let b = enc_i(&InstructionPacket::read(1, 36, 2));
    assert_eq!(
        all_i(&b[..6]),
        std::vec![Err(DecodeError::Truncated {
            expected: Some(8),
            got: 6
        })]
    );
    assert_eq!(
        all_i(&b[..3]),
        std::vec![Err(DecodeError::Truncated {
            expected: None,
            got: 3
        })]
    );
    // Cut by a new packet.
    let mut input = b[..6].to_vec();
    let ping = enc_i(&InstructionPacket::ping(2));
    input.extend_from_slice(&ping);
    input.extend_from_slice(&ping);
    let ev = all_i(&input);
    assert_eq!(
        ev[0],
        Err(DecodeError::Truncated {
            expected: Some(8),
            got: 6
        })
    );
    assert_eq!(ev.iter().filter(|e| e.is_ok()).count(), 2, "{ev:?}");
}

#[test]
fn error_length_invalid() {
    assert_eq!(
        all_i(&[0xFF, 0xFF, 1, 1, 1, 0xFC]),
        std::vec![Err(DecodeError::LengthInvalid { len: 1 })]
    );
    assert_eq!(
        all_s(&[0xFF, 0xFF, 1, 200]),
        std::vec![Err(DecodeError::LengthInvalid { len: 200 })]
    );
}

#[test]
fn error_unknown_instruction_and_params() {
    let mut buf = [0u8; MAX_PACKET];
    let n = encode_raw(1, 0x42, &[], &mut buf).unwrap();
    assert_eq!(
        all_i(&buf[..n]),
        std::vec![Err(DecodeError::UnknownInstruction { code: 0x42 })]
    );
    let n = encode_raw(1, 0x02, &[36], &mut buf).unwrap();
    assert_eq!(
        all_i(&buf[..n]),
        std::vec![Err(DecodeError::InvalidParams {
            instruction: InstructionCode::Read,
            len: 1
        })]
    );
    let n = encode_raw(1, 0x01, &[0], &mut buf).unwrap();
    assert_eq!(
        all_i(&buf[..n]),
        std::vec![Err(DecodeError::InvalidParams {
            instruction: InstructionCode::Ping,
            len: 1
        })]
    );
    let n = encode_raw(1, 0x03, &[30], &mut buf).unwrap();
    assert_eq!(
        all_i(&buf[..n]),
        std::vec![Err(DecodeError::InvalidParams {
            instruction: InstructionCode::Write,
            len: 1
        })]
    );
    // SYNC_WRITE not broadcast, or not whole blocks.
    let n = encode_raw(1, 0x83, &[30, 2, 1, 0, 2], &mut buf).unwrap();
    assert!(matches!(
        all_i(&buf[..n])[0],
        Err(DecodeError::InvalidParams { .. })
    ));
    let n = encode_raw(BROADCAST_ID, 0x83, &[30, 2, 1, 0], &mut buf).unwrap();
    assert!(matches!(
        all_i(&buf[..n])[0],
        Err(DecodeError::InvalidParams { .. })
    ));
    // Status from the broadcast ID.
    let n = encode_raw(BROADCAST_ID, 0, &[], &mut buf).unwrap();
    assert_eq!(
        all_s(&buf[..n]),
        std::vec![Err(DecodeError::InvalidId { id: 0xFE })]
    );
}

#[test]
fn encode_errors() {
    let mut small = [0u8; 4];
    assert_eq!(
        InstructionPacket::ping(1).encode(&mut small),
        Err(EncodeError::BufferTooSmall {
            needed: 6,
            available: 4
        })
    );
    let mut buf = [0u8; 300];
    assert_eq!(
        encode_raw(0xFF, 1, &[], &mut buf),
        Err(EncodeError::InvalidId)
    );
    assert_eq!(
        encode_raw(1, 1, &[0; MAX_PARAMS + 1], &mut buf),
        Err(EncodeError::TooManyParams {
            len: MAX_PARAMS + 1
        })
    );
    assert_eq!(
        InstructionPacket::sync_write(30, 2, &[(1, &[0])]),
        Err(EncodeError::InvalidParams)
    );
}

#[test]
fn status_display_and_flags() {
    let s =
        StatusPacket::with_params(7, ErrorFlags::OVERLOAD | ErrorFlags::CHECKSUM, &[0, 2]).unwrap();
    assert_eq!(s.to_string(), "←7 checksum|overload [00 02]");
    assert_eq!(s.param_u16(0), Some(512));
    assert_eq!(s.param_u16(1), None);
    assert_eq!(ErrorFlags::NONE.to_string(), "ok");
    assert_eq!(ErrorFlags::from_bits_retain(0x7F).names().count(), 7);
}

#[test]
fn control_table() {
    let img = default_image();
    assert_eq!(u16::from_le_bytes([img[0], img[1]]), 12);
    assert_eq!(img[addr::BAUD_RATE as usize], 1);
    assert_eq!(img[addr::RETURN_DELAY_TIME as usize], 250);
    assert_eq!(u16::from_le_bytes([img[8], img[9]]), 1023);
    assert_eq!(u16::from_le_bytes([img[14], img[15]]), 1023);
    assert_eq!(img[addr::STATUS_RETURN_LEVEL as usize], 2);
    assert_eq!(register_at(32).unwrap().name, "Moving Speed");
    assert_eq!(register_containing(37).unwrap().name, "Present Position");
    assert_eq!(register_named("goal position").unwrap().address, 30);
    assert!(register_at(1).is_none());
    // Sorted, no overlap, sizes 1 or 2, inside the table.
    let mut end = 0;
    for r in AX12_CONTROL_TABLE {
        assert!(r.size == 1 || r.size == 2);
        assert!(r.address >= end, "{} overlaps", r.name);
        end = r.address + r.size;
        assert!(end as usize <= CONTROL_TABLE_SIZE);
        if r.access == Access::R {
            assert!(r.address < 4 || r.area == Area::Ram);
        }
    }
}
