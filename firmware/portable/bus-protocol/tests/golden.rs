//! Golden vectors (insta snapshots). Regenerate with
//! `INSTA_UPDATE=always cargo test -p bus-protocol --test golden` (or `cargo insta accept`).

use bus_protocol::{Address, Decoder, Frame, MoveServos, MAX_FRAME};
use stream_core::testkit::hex;

/// The seed's `Move_3_Servos(12, 12546, 0, 17, 512, 200, 38, 125, 300, 1000)` broadcast by the IA.
fn seed_frame() -> Frame {
    Frame::new(
        Address::IA,
        Address::BROADCAST,
        MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]).unwrap(),
    )
}

#[test]
fn seed_move_3_servos_payload_length_is_18() {
    let mut buf = [0u8; MAX_FRAME];
    let n = seed_frame().encode(&mut buf).unwrap();
    assert_eq!(buf[5], 18, "length byte");
    assert_eq!(n - bus_protocol::OVERHEAD, 18);
}

#[test]
fn seed_move_3_servos_golden() {
    let frame = seed_frame();
    let mut buf = [0u8; MAX_FRAME];
    let n = frame.encode(&mut buf).unwrap();
    let bytes = &buf[..n];
    // The snapshot must also decode back to the same frame.
    let decoded: Vec<_> = Decoder::new().events(bytes).collect();
    assert_eq!(decoded, vec![Ok(frame.clone())]);
    // Absolute snapshot path: does not depend on `cargo metadata` finding the workspace.
    insta::with_settings!({ snapshot_path => concat!(env!("CARGO_MANIFEST_DIR"), "/tests/snapshots") }, {
        insta::assert_snapshot!("seed_move_3_servos", format!("{}\n{}", hex(bytes), frame));
    });
}
