//! Fuzz seed corpus (generated from the encoders) and its replay as a regression test.
//! Regenerate: `UPDATE_CORPUS=1 cargo test -p dynamixel --test corpus write_fuzz_corpus`.

use dynamixel::*;
use stream_core::testkit::FuzzDir;

fn fuzz_dir() -> FuzzDir {
    FuzzDir::of_crate(env!("CARGO_MANIFEST_DIR"))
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

fn instruction_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let mut v = vec![
        ("ping", enc_i(&InstructionPacket::ping(7))),
        (
            "read",
            enc_i(&InstructionPacket::read(7, addr::PRESENT_POSITION, 2)),
        ),
        (
            "write",
            enc_i(&InstructionPacket::write(7, addr::GOAL_POSITION, &[0, 2]).unwrap()),
        ),
        (
            "reg_write",
            enc_i(&InstructionPacket {
                id: 6,
                command: Command::RegWrite {
                    address: 30,
                    data: heapless::Vec::from_slice(&[1, 2]).unwrap(),
                },
            }),
        ),
        (
            "action",
            enc_i(&InstructionPacket {
                id: BROADCAST_ID,
                command: Command::Action,
            }),
        ),
        (
            "reset",
            enc_i(&InstructionPacket {
                id: 8,
                command: Command::Reset,
            }),
        ),
        (
            "sync_write",
            enc_i(
                &InstructionPacket::sync_write(
                    30,
                    4,
                    &[(6, &[0, 2, 10, 0]), (7, &[255, 3, 20, 0])],
                )
                .unwrap(),
            ),
        ),
    ];
    let mut g = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF, 0xFF];
    g.extend_from_slice(&v[2].1);
    v.push(("garbage_then_write", g));
    let mut cut = v[6].1[..9].to_vec();
    cut.extend_from_slice(&v[0].1);
    v.push(("truncated_then_ping", cut));
    v
}

fn status_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let mut v = vec![
        ("ok", enc_s(&StatusPacket::new(7, ErrorFlags::NONE))),
        (
            "read_data",
            enc_s(&StatusPacket::with_params(7, ErrorFlags::NONE, &[0, 2]).unwrap()),
        ),
        (
            "errors",
            enc_s(&StatusPacket::new(
                8,
                ErrorFlags::OVERLOAD | ErrorFlags::OVERHEATING,
            )),
        ),
    ];
    let mut bad = v[1].1.clone();
    *bad.last_mut().unwrap() ^= 0x10;
    bad.extend_from_slice(&v[0].1);
    v.push(("bad_checksum_then_ok", bad));
    v.push(("length_invalid", vec![0xFF, 0xFF, 7, 0, 0]));
    v
}

#[test]
fn write_fuzz_corpus() {
    let dir = fuzz_dir();
    dir.write_seeds("decode_instruction", instruction_seeds());
    dir.write_seeds("decode_status", status_seeds());
}

/// The committed seeds are what the generators write today (regenerate with `UPDATE_CORPUS=1`).
#[test]
fn committed_seeds_are_current() {
    if std::env::var_os(stream_core::testkit::UPDATE_CORPUS).is_some() {
        return; // `write_fuzz_corpus` is writing them.
    }
    let dir = fuzz_dir();
    for (target, seeds) in [
        ("decode_instruction", instruction_seeds()),
        ("decode_status", status_seeds()),
    ] {
        for (name, bytes) in seeds {
            assert!(
                dir.seed_is_current(target, name, &bytes),
                "fuzz/corpus/{target}/{name} is stale: UPDATE_CORPUS=1 cargo test -p dynamixel --test corpus write_fuzz_corpus"
            );
        }
    }
}

fn check(bytes: &[u8]) {
    InstructionDecoder::new().feed_all(bytes, |e| {
        if let Ok(p) = e {
            let re = enc_i(&p);
            assert!(bytes.windows(re.len()).any(|w| w == &re[..]));
        }
    });
    StatusDecoder::new().feed_all(bytes, |e| {
        if let Ok(p) = e {
            let re = enc_s(&p);
            assert!(bytes.windows(re.len()).any(|w| w == &re[..]));
        }
    });
}

#[test]
fn replay_fuzz_corpus_and_regressions() {
    fuzz_dir().replay(&["decode_instruction", "decode_status"], |_, bytes| {
        check(bytes)
    });
}

#[test]
fn seeds_decode() {
    for (name, b) in instruction_seeds() {
        check(&b);
        let mut ok = 0;
        InstructionDecoder::new().feed_all(&b, |e| ok += e.is_ok() as usize);
        assert!(ok >= 1, "{name}");
    }
    for (_, b) in status_seeds() {
        check(&b);
    }
}
