//! The fuzz seed corpus of bus-protocol's `decode` target, generated from the encoder: one
//! frame per instruction, the worked examples and broken variants. Written by `just corpus`
//! (`examples/write_bus_protocol_corpus.rs`), checked by `tests/corpus.rs`.

use bus_protocol::*;
use stream_core::testkit::FuzzDir;

/// The fuzz target the seeds are for.
pub const TARGET: &str = "decode";

/// The crate's `fuzz/` directory.
pub fn fuzz_dir() -> FuzzDir {
    FuzzDir::of_crate(env!("CARGO_MANIFEST_DIR"))
}

/// A fuzz target's seeds: (file name, bytes).
pub type Seeds = Vec<(String, Vec<u8>)>;

/// Every fuzz target and its seeds.
pub fn corpus() -> Vec<(&'static str, Seeds)> {
    vec![(TARGET, seeds())]
}

/// The encoded frame.
pub fn enc(f: &Frame) -> Vec<u8> {
    f.to_bytes().unwrap().to_vec()
}

/// The seed inputs: one frame per instruction, the worked examples, and broken variants.
pub fn seeds() -> Vec<(String, Vec<u8>)> {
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
