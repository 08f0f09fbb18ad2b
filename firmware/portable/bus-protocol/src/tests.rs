//! Unit and property tests of the codec (they need the crate-private proptest generators).

use std::string::ToString;
use std::vec::Vec;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::frame::{sync1, SYNC0};
use crate::*;

fn arb_src() -> impl Strategy<Value = Address> {
    prop_oneof![Just(0u8), 1u8..=15, Just(0x10)].prop_map(|a| Address::new(a).unwrap())
}

fn arb_dst() -> impl Strategy<Value = Address> {
    prop_oneof![Just(0u8), 1u8..=15, Just(0x10), Just(0xFF)].prop_map(|a| Address::new(a).unwrap())
}

fn arb_frame_of(i: Instruction) -> impl Strategy<Value = Frame> {
    (arb_src(), arb_dst(), Message::arb_for(i)).prop_map(|(src, dst, message)| Frame {
        src,
        dst,
        message,
    })
}

fn arb_frame() -> impl Strategy<Value = Frame> {
    proptest::sample::select(Instruction::ALL).prop_flat_map(arb_frame_of)
}

fn bytes_of(f: &Frame) -> Vec<u8> {
    f.to_bytes().unwrap().to_vec()
}

fn decode_all(bytes: &[u8]) -> Vec<Result<Frame, DecodeError>> {
    let mut d = Decoder::new();
    let mut out: Vec<_> = d.events(bytes).collect();
    while let Some(e) = d.idle() {
        out.push(e);
        while let Some(e) = d.poll() {
            out.push(e);
        }
    }
    out
}

#[test]
fn round_trip_every_instruction() {
    for &i in Instruction::ALL {
        let mut runner = TestRunner::new(Config {
            cases: 128,
            ..Config::default()
        });
        runner
            .run(&arb_frame_of(i), |f| {
                let bytes = bytes_of(&f);
                prop_assert!(bytes.len() <= MAX_FRAME);
                let info = i.info();
                let plen = bytes.len() - OVERHEAD;
                prop_assert!(plen >= info.min_len && plen <= info.max_len);
                prop_assert_eq!(Frame::decode(&bytes), Ok(f.clone()));
                prop_assert_eq!(decode_all(&bytes), std::vec![Ok(f.clone())]);
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{i}: {e}"));
    }
}

#[test]
fn table_is_consistent() {
    let mut codes: Vec<u8> = INSTRUCTIONS.iter().map(|i| i.code).collect();
    let n = codes.len();
    codes.sort();
    codes.dedup();
    assert_eq!(codes.len(), n, "duplicate instruction code");
    for (info, &i) in INSTRUCTIONS.iter().zip(Instruction::ALL) {
        assert_eq!(info.instruction, i);
        assert_eq!(i.info().code, i.code());
        assert_eq!(Instruction::from_code(i.code()), Some(i));
        assert!(
            info.max_len <= MAX_PAYLOAD,
            "{} can exceed the maximum payload",
            info.name
        );
        assert!(
            !info.doc.trim().is_empty(),
            "{} has no description",
            info.name
        );
    }
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let events = decode_all(&bytes);
        // Every frame reported must re-encode to bytes present in the input.
        for e in events.into_iter().flatten() {
            let enc = bytes_of(&e);
            prop_assert!(bytes.windows(enc.len()).any(|w| w == &enc[..]));
        }
    }

    #[test]
    fn sync_heavy_bytes_never_panic(bytes in proptest::collection::vec(
        prop_oneof![Just(SYNC0), Just(sync1(1)), Just(0x52), any::<u8>()], 0..600)) {
        let _ = decode_all(&bytes);
    }

    #[test]
    fn garbage_then_frame_resyncs(
        garbage in proptest::collection::vec(
            prop_oneof![Just(SYNC0), Just(sync1(1)), any::<u8>()], 0..300),
        f in arb_frame(),
    ) {
        let mut input = garbage.clone();
        input.extend_from_slice(&bytes_of(&f));
        let events = decode_all(&input);
        prop_assert!(events.iter().any(|e| e.as_ref() == Ok(&f)), "frame lost: {:?}", events);
        // And the frame is the last event.
        prop_assert_eq!(events.last(), Some(&Ok(f)));
    }

    #[test]
    fn frame_inside_broken_frame_is_found(f in arb_frame(), cut in 2usize..40) {
        // A frame cut short (collision) immediately followed by a good one.
        let first = bytes_of(&Frame::new(Address::IA, Address::BROADCAST,
            MoveServos::new(100, &[(10, 1, 2), (11, 3, 4), (12, 5, 6), (13, 7, 8), (14, 9, 10),
                (15, 11, 12), (16, 13, 14), (17, 15, 16)]).unwrap()));
        let mut input = first[..cut.min(first.len() - 1)].to_vec();
        input.extend_from_slice(&bytes_of(&f));
        let events = decode_all(&input);
        prop_assert!(events.iter().any(|e| e.as_ref() == Ok(&f)), "frame lost: {:?}", events);
    }

    #[test]
    fn single_bit_flips_are_detected(f in arb_frame(), bit in 0usize..(8 * MAX_FRAME)) {
        let mut bytes = bytes_of(&f);
        let bit = bit % (bytes.len() * 8);
        bytes[bit / 8] ^= 1 << (bit % 8);
        let events = decode_all(&bytes);
        prop_assert!(!events.iter().any(|e| e.as_ref() == Ok(&f)));
    }
}

fn seed_bytes() -> Vec<u8> {
    bytes_of(&crate::spec::seed_move_3_servos())
}

#[test]
fn seed_payload_is_18_bytes() {
    let b = seed_bytes();
    assert_eq!(b[5], 18);
    assert_eq!(b.len(), 18 + OVERHEAD);
    assert_eq!(
        &b[6..],
        &[
            3, 0xE8, 0x03, 12, 0x02, 0x31, 0x00, 0x00, 17, 0x00, 0x02, 0xC8, 0x00, 38, 0x7D, 0x00,
            0x2C, 0x01, b[24], b[25]
        ]
    );
}

#[test]
fn crc_catalogue_check_value() {
    assert_eq!(crc16(b"123456789"), 0x29B1);
    // Whole-frame CRC residue is 0 (CRC sent high byte first).
    assert_eq!(crc16(&seed_bytes()), 0);
}

#[test]
fn error_bad_crc() {
    let mut b = seed_bytes();
    let n = b.len();
    b[n - 1] ^= 0xFF;
    let ev = decode_all(&b);
    assert!(matches!(ev[0], Err(DecodeError::BadCrc { .. })), "{ev:?}");
}

#[test]
fn error_too_long() {
    let b = [SYNC0, sync1(1), 0xFF, 0x00, 0x10, (MAX_PAYLOAD + 1) as u8];
    let ev = decode_all(&b);
    assert_eq!(ev[0], Err(DecodeError::TooLong { len: 121 }));
    let mut d = Decoder::new();
    // Reported as soon as the length byte arrives.
    let r: Vec<_> = b.iter().filter_map(|&x| d.push(x)).collect();
    assert_eq!(r, std::vec![Err(DecodeError::TooLong { len: 121 })]);
}

#[test]
fn error_truncated_by_idle() {
    let b = seed_bytes();
    let mut d = Decoder::new();
    for &x in &b[..10] {
        assert!(d.push(x).is_none());
    }
    assert_eq!(
        d.idle(),
        Some(Err(DecodeError::Truncated {
            expected: Some(26),
            got: 10
        }))
    );
    assert_eq!(d.last_span(), Span { start: 0, len: 10 });
    while d.poll().is_some() {}
    assert!(d.raw().buffered().is_empty());
    // Header incomplete.
    let mut d = Decoder::new();
    for &x in &b[..4] {
        d.push(x);
    }
    assert_eq!(
        d.idle(),
        Some(Err(DecodeError::Truncated {
            expected: None,
            got: 4
        }))
    );
}

#[test]
fn error_truncated_by_new_sync() {
    let b = seed_bytes();
    let stop = bytes_of(&Frame::new(Address::IA, Address::BROADCAST, Stop {}));
    let mut input = b[..12].to_vec();
    input.extend_from_slice(&stop);
    input.extend_from_slice(&stop);
    input.extend_from_slice(&stop);
    let ev = decode_all(&input);
    assert_eq!(
        ev[0],
        Err(DecodeError::Truncated {
            expected: Some(26),
            got: 12
        })
    );
    let stops = ev
        .iter()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|f| f.message == Message::Stop(Stop {}))
        })
        .count();
    assert_eq!(stops, 3, "{ev:?}");
}

#[test]
fn error_unknown_instruction_keeps_raw_frame() {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode_raw(1, 0x01, 0x00, 0x7E, &[1, 2, 3], &mut buf).unwrap();
    assert_eq!(
        decode_all(&buf[..n]),
        std::vec![Err(DecodeError::UnknownInstruction { code: 0x7E })]
    );
    let mut raw = FrameDecoder::new();
    let frames: Vec<_> = raw.events(&buf[..n]).collect();
    let f = frames[0].as_ref().unwrap();
    assert_eq!(f.header.instruction, 0x7E);
    assert_eq!(&f.payload[..], &[1, 2, 3]);
    assert_eq!(f.span, Span { start: 0, len: n });
}

#[test]
fn error_malformed_payloads() {
    let mut buf = [0u8; MAX_FRAME];
    let cases: &[(u8, &[u8], PayloadError)] = &[
        // Wrong length (too short, too long).
        (0x20, &[1, 2, 3], PayloadError::TooShort { field: "y_mm" }),
        (0x22, &[0], PayloadError::TrailingBytes { extra: 1 }),
        // Invalid enum value.
        (
            0x28,
            &[9],
            PayloadError::InvalidValue {
                field: "state",
                value: 9,
            },
        ),
        // Invalid boolean.
        (
            0x41,
            &[2],
            PayloadError::InvalidValue {
                field: "on",
                value: 2,
            },
        ),
        // Count / length mismatch.
        (
            0x10,
            &[2, 0xE8, 0x03, 12, 0, 0, 0, 0],
            PayloadError::CountMismatch {
                field: "count",
                declared: 2,
                actual: 1,
            },
        ),
        // Servo that does not exist.
        (
            0x10,
            &[1, 0, 0, 9, 0, 0, 0, 0],
            PayloadError::InvalidValue {
                field: "id",
                value: 9,
            },
        ),
        (
            0x10,
            &[1, 0, 0, 160, 0, 0, 0, 0],
            PayloadError::InvalidValue {
                field: "id",
                value: 160,
            },
        ),
        // Log chunk longer than 64 data bytes.
        (
            0x61,
            &[0; 10 + 65],
            PayloadError::CountMismatch {
                field: "data",
                declared: 65,
                actual: 64,
            },
        ),
    ];
    for (code, payload, err) in cases {
        let n = encode_raw(1, 0x01, 0x00, *code, payload, &mut buf).unwrap();
        let instruction = Instruction::from_code(*code).unwrap();
        assert_eq!(
            decode_all(&buf[..n]),
            std::vec![Err(DecodeError::Malformed {
                instruction,
                error: *err
            })],
            "instruction {instruction}"
        );
    }
}

#[test]
fn error_invalid_address_and_version() {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode_raw(1, 0x42, 0x00, 0x22, &[], &mut buf).unwrap();
    assert_eq!(
        decode_all(&buf[..n]),
        std::vec![Err(DecodeError::InvalidAddress {
            field: "destination",
            value: 0x42
        })]
    );
    let n = encode_raw(1, 0x01, 0xFF, 0x22, &[], &mut buf).unwrap();
    assert_eq!(
        decode_all(&buf[..n]),
        std::vec![Err(DecodeError::InvalidAddress {
            field: "source",
            value: 0xFF
        })]
    );
    let n = encode_raw(2, 0x01, 0x00, 0x22, &[], &mut buf).unwrap();
    assert_eq!(
        decode_all(&buf[..n])[0],
        Err(DecodeError::UnsupportedVersion { version: 2 })
    );
}

#[test]
fn encode_errors() {
    let f = crate::spec::seed_move_3_servos();
    let mut small = [0u8; 20];
    assert_eq!(
        f.encode(&mut small),
        Err(EncodeError::BufferTooSmall {
            needed: 26,
            available: 20
        })
    );
    let mut tiny = [0u8; 3];
    assert!(matches!(
        f.encode(&mut tiny),
        Err(EncodeError::BufferTooSmall { .. })
    ));
    let mut buf = [0u8; 300];
    assert_eq!(
        encode_raw(1, 0, 0, 0, &[0; MAX_PAYLOAD + 1], &mut buf),
        Err(EncodeError::PayloadTooLong {
            len: MAX_PAYLOAD + 1
        })
    );
    assert!(MoveServos::new(10, &[(5, 0, 0)]).is_err());
    assert!(MoveServos::new(10, &[(10, 0, 0); MAX_MOVE_SERVOS + 1]).is_err());
}

#[test]
fn spans_and_stats() {
    let stop = bytes_of(&Frame::new(Address::IA, Address::BROADCAST, Stop {}));
    let mut input = std::vec![0u8, 1, 2];
    input.extend_from_slice(&stop);
    input.extend_from_slice(&[9, 9]);
    input.extend_from_slice(&stop);
    let mut d = FrameDecoder::new();
    let spans: Vec<Span> = d.events(&input).map(|r| r.unwrap().span).collect();
    assert_eq!(
        spans,
        std::vec![Span { start: 3, len: 8 }, Span { start: 13, len: 8 }]
    );
    assert_eq!(d.stats().frames, 2);
    assert_eq!(d.stats().skipped, 5);
    assert_eq!(d.stream_offset(), input.len() as u64);
}

#[test]
fn trace_display() {
    assert_eq!(
        crate::spec::seed_move_3_servos().to_string(),
        "IA→ALL MoveServos 1000ms [12→12546 τ0, 17→512 τ200, 38→125 τ300]"
    );
    let f = Frame::new(
        Address::multi_function(2).unwrap(),
        Address::IA,
        InputsReport {
            contacts: 5,
            digital: 1,
            analog: [1, 2, 3, 4000],
        },
    );
    assert_eq!(
        f.to_string(),
        "MF2→IA InputsReport contacts=5 digital=1 analog=[1, 2, 3, 4000]"
    );
    let f = Frame::new(
        Address::POWER,
        Address::IA,
        BatteryReport {
            voltage_mv: 16800,
            estop: EstopState::Pressed,
            power_on: false,
        },
    );
    assert_eq!(
        f.to_string(),
        "PWR→IA BatteryReport voltage_mv=16800 estop=Pressed power_on=false"
    );
    assert_eq!(
        DecodeError::Malformed {
            instruction: Instruction::MotionStatus,
            error: PayloadError::InvalidValue {
                field: "state",
                value: 9
            }
        }
        .to_string(),
        "malformed MotionStatus payload: invalid value 9 (0x9) in field `state`"
    );
}

#[test]
fn move_servos_for_board() {
    let f = crate::spec::seed_move_3_servos();
    let Message::MoveServos(m) = &f.message else {
        panic!()
    };
    let b1 = Address::multi_function(1).unwrap();
    let ids: Vec<u8> = m.for_board(b1).map(|s| s.id.raw()).collect();
    assert_eq!(ids, std::vec![12, 17]);
    assert_eq!(m.servos[1].id.local(), LocalServo::Ax12(7));
}

proptest! {
    /// The host's fast CRC, the boards' nibble CRC and the reference table agree.
    #[test]
    fn host_and_board_crcs_agree(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        prop_assert_eq!(crc16(&bytes), CRC.checksum(&bytes));
        prop_assert_eq!(crate::frame::crc16_nibble(&bytes), CRC.checksum(&bytes));
    }
}

#[test]
fn layout_table_matches_the_layouts() {
    // The boards read the fixed layouts from the flat table, the hosts through a match.
    for &i in Instruction::ALL {
        let table: std::vec::Vec<_> = i.fields_by_table().iter().collect();
        assert_eq!(table, i.fields_by_match(), "{i}");
    }
}

#[test]
fn routing_matches_the_table() {
    for info in INSTRUCTIONS {
        assert_eq!(info.instruction.senders(), info.from, "{}", info.name);
        assert_eq!(info.instruction.addressees(), info.to, "{}", info.name);
    }
}

#[test]
fn code_search_matches_the_codes() {
    // The boards find instruction codes by a search of the table, the hosts by a match.
    for code in 0..=u8::MAX {
        assert_eq!(
            Instruction::from_code_by_search(code),
            Instruction::from_code_by_match(code),
            "{code:#04x}"
        );
    }
}

#[test]
fn table_and_field_decoders_agree() {
    // The boards decode payloads through the layout table, the hosts field by field: same
    // messages, same errors, on every length up to past the maximum and many byte patterns.
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x as u8
    };
    for info in INSTRUCTIONS {
        for len in 0..=(info.max_len + 2).min(MAX_PAYLOAD) {
            for round in 0..64 {
                let payload: std::vec::Vec<u8> = (0..len)
                    .map(|_| match round % 4 {
                        // Small values: valid enums, booleans and counts.
                        0 => next() % 3,
                        1 => next() % 24,
                        _ => next(),
                    })
                    .collect();
                let (mut a, mut b) = (
                    Message::NothingToSend(NothingToSend {}),
                    Message::NothingToSend(NothingToSend {}),
                );
                let ta = Message::decode_by_table(info.instruction, &payload, &mut a);
                let tb = Message::decode_by_field(info.instruction, &payload, &mut b);
                assert_eq!(ta, tb, "{} {payload:02x?}", info.name);
                if ta.is_ok() {
                    assert_eq!(a, b, "{} {payload:02x?}", info.name);
                }
            }
        }
    }
}

/// A proptest case CI met: garbage holding a "frame" whose CRC matches by chance, with a
/// destination no node has and a length that reaches into the real frame after it. Refused,
/// it is rescanned like any broken frame, and the real one is found.
#[test]
fn a_garbage_frame_whose_crc_matches_by_chance_does_not_swallow_the_next_one() {
    let garbage = [
        165, 81, 156, 81, 218, 81, 65, 13, 165, 165, 163, 165, 81, 81, 81, 81, 165, 165, 81, 165,
        81, 165, 165, 165, 165, 129, 165, 57, 201, 225, 165, 165, 165, 81, 81, 50, 165, 145, 165,
        136, 59, 81, 37, 165, 190, 165, 81, 81, 165, 81, 11, 171, 165, 87, 81, 180, 81, 81, 81,
        165, 137, 165, 165, 165, 165, 194, 81, 253, 165, 81, 112, 148, 165, 81, 165, 165, 81, 81,
        81, 81, 165, 81, 118, 165,
    ];
    let f = Frame {
        dst: Address::BROADCAST,
        src: Address::new(16).unwrap(),
        message: Message::LogRequest(LogRequest { chunk: 0 }),
    };
    let mut input = garbage.to_vec();
    input.extend_from_slice(&bytes_of(&f));
    // The garbage "frame" from offset 0 checks out as far as the CRC goes, and is 89 bytes
    // long: past the garbage's 84, into the real frame.
    let mut raw = FrameDecoder::new();
    let mut first = None;
    raw.feed(&input, |e| {
        if first.is_none() {
            first = Some(e.map(|r| r.to_owned()));
        }
    });
    let first = first.expect("an event").expect("the CRC matches by chance");
    assert_eq!(first.header.dst, 156);
    let events = decode_all(&input);
    assert_eq!(
        events.first(),
        Some(&Err(DecodeError::InvalidAddress {
            field: "destination",
            value: 156
        }))
    );
    assert_eq!(events.last(), Some(&Ok(f)), "{events:?}");
}
