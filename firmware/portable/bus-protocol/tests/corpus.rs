//! The fuzz seed corpus: generated from the encoder, and replayed (with `fuzz/regressions/`)
//! through the decoder by a normal test so CI needs no nightly toolchain.
//!
//! Regenerate: `UPDATE_CORPUS=1 cargo test -p bus-protocol --test corpus write_fuzz_corpus`.

use bus_protocol::*;
use stream_core::testkit::FuzzDir;

fn fuzz_dir() -> FuzzDir {
    FuzzDir::of_crate(env!("CARGO_MANIFEST_DIR"))
}

fn enc(f: &Frame) -> Vec<u8> {
    f.to_bytes().unwrap().to_vec()
}

/// The seed inputs: one frame per instruction, the worked examples, and broken variants.
fn seeds() -> Vec<(String, Vec<u8>)> {
    let mf1 = Address::multi_function(1).unwrap();
    let mut out = Vec::new();
    let seed = enc(&Frame::new(
        Address::IA,
        Address::BROADCAST,
        MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]).unwrap(),
    ));
    out.push(("seed_move_3_servos".to_string(), seed.clone()));
    let mut buf = [0u8; MAX_FRAME];
    for info in INSTRUCTIONS {
        // A payload of the minimum length, filled with 1 (valid for most layouts).
        let payload = vec![1u8; info.min_len];
        let n = encode_raw(VERSION, mf1.raw(), 0, info.code, &payload, &mut buf).unwrap();
        out.push((
            format!("instr_{:02x}_{}", info.code, info.name.to_lowercase()),
            buf[..n].to_vec(),
        ));
    }
    let goto = enc(&Frame::new(
        Address::IA,
        mf1,
        Goto {
            x_mm: 1500,
            y_mm: -200,
        },
    ));
    let pose = enc(&Frame::new(
        mf1,
        Address::IA,
        PoseReport {
            x_mm: 1,
            y_mm: 2,
            theta_mrad: 3,
        },
    ));
    let mut garbage_then = vec![0x00, 0xFF, 0xA5, 0x13, 0xA5, 0x51, 0x01];
    garbage_then.extend_from_slice(&goto);
    out.push(("garbage_then_goto".into(), garbage_then));
    let mut cut = seed[..11].to_vec();
    cut.extend_from_slice(&pose);
    out.push(("truncated_then_pose".into(), cut));
    let mut bad = goto.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x55;
    bad.extend_from_slice(&pose);
    out.push(("bad_crc_then_pose".into(), bad));
    out.push((
        "too_long".into(),
        vec![0xA5, 0x51, 0xFF, 0x00, 0x10, 200, 1, 2, 3],
    ));
    let mut two = goto.clone();
    two.extend_from_slice(&pose);
    two.extend_from_slice(&seed);
    out.push(("three_frames".into(), two));
    out
}

#[test]
fn write_fuzz_corpus() {
    fuzz_dir().write_seeds("decode", seeds());
}

/// The committed seeds are what `seeds()` writes today (regenerate with `UPDATE_CORPUS=1`).
#[test]
fn committed_seeds_are_current() {
    if std::env::var_os(stream_core::testkit::UPDATE_CORPUS).is_some() {
        return; // `write_fuzz_corpus` is writing them.
    }
    let dir = fuzz_dir();
    for (name, bytes) in seeds() {
        assert!(
            dir.seed_is_current("decode", &name, &bytes),
            "fuzz/corpus/decode/{name} is stale: UPDATE_CORPUS=1 cargo test -p bus-protocol --test corpus write_fuzz_corpus"
        );
    }
}

/// What the fuzz target does: decode everything, check invariants.
fn check(bytes: &[u8]) {
    let mut d = Decoder::new();
    let mut events: Vec<_> = d.events(bytes).collect();
    while let Some(e) = d.idle() {
        events.push(e);
        while let Some(e) = d.poll() {
            events.push(e);
        }
    }
    for f in events.into_iter().flatten() {
        let re = enc(&f);
        assert!(
            bytes.windows(re.len()).any(|w| w == &re[..]),
            "re-encoded frame not in input"
        );
    }
}

#[test]
fn replay_fuzz_corpus_and_regressions() {
    fuzz_dir().replay(&["decode"], |_, bytes| check(bytes));
}

#[test]
fn seeds_decode_as_expected() {
    for (name, bytes) in seeds() {
        check(&bytes);
        if name == "three_frames" {
            let ok = Decoder::new().events(&bytes).filter(|e| e.is_ok()).count();
            assert_eq!(ok, 3);
        }
    }
}
