//! The fuzz seed corpora of dynamixel's `decode_instruction` and `decode_status` targets,
//! generated from the encoders. Written by `just corpus`
//! (`examples/write_dynamixel_corpus.rs`), checked by `tests/corpus.rs`.

use dynamixel::*;
use stream_core::testkit::FuzzDir;

/// The crate's `fuzz/` directory.
pub fn fuzz_dir() -> FuzzDir {
    FuzzDir::of_crate(env!("CARGO_MANIFEST_DIR"))
}

/// A fuzz target's seeds: (file name, bytes).
pub type Seeds = Vec<(&'static str, Vec<u8>)>;

/// Every fuzz target and its seeds.
pub fn corpus() -> Vec<(&'static str, Seeds)> {
    vec![
        ("decode_instruction", instruction_seeds()),
        ("decode_status", status_seeds()),
    ]
}

/// The encoded instruction packet.
pub fn enc_i(p: &InstructionPacket) -> Vec<u8> {
    let mut b = [0u8; MAX_PACKET];
    let n = p.encode(&mut b).unwrap();
    b[..n].to_vec()
}

/// The encoded status packet.
pub fn enc_s(p: &StatusPacket) -> Vec<u8> {
    let mut b = [0u8; MAX_PACKET];
    let n = p.encode(&mut b).unwrap();
    b[..n].to_vec()
}

/// The `decode_instruction` target's seeds.
pub fn instruction_seeds() -> Vec<(&'static str, Vec<u8>)> {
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

/// The `decode_status` target's seeds.
pub fn status_seeds() -> Vec<(&'static str, Vec<u8>)> {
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
