//! Golden packets (insta). Regenerate: `INSTA_UPDATE=always cargo test -p dynamixel --test golden`.

use dynamixel::*;
use stream_core::testkit::hex;

#[test]
fn seed_servo_17_move_packets() {
    // What MF board 1 sends AX-12 7 for the seed's servo 17 (512, torque 200, 1000 ms) when the
    // servo is at 0: torque limit, moving speed, goal position.
    let speed = moving_speed_for(0, 512, 1000);
    let mut out = String::new();
    let mut buf = [0u8; MAX_PACKET];
    for (a, v) in [
        (addr::TORQUE_LIMIT, 200u16),
        (addr::MOVING_SPEED, speed),
        (addr::GOAL_POSITION, 512),
    ] {
        let p = InstructionPacket::write(7, a, &v.to_le_bytes()).unwrap();
        let n = p.encode(&mut buf).unwrap();
        out.push_str(&format!("{}  {}\n", hex(&buf[..n]), p));
    }
    let st = StatusPacket::new(7, ErrorFlags::NONE);
    let n = st.encode(&mut buf).unwrap();
    out.push_str(&format!("{}  {}\n", hex(&buf[..n]), st));
    // Absolute snapshot path: does not depend on `cargo metadata` finding the workspace.
    insta::with_settings!({ snapshot_path => concat!(env!("CARGO_MANIFEST_DIR"), "/tests/snapshots") }, {
        insta::assert_snapshot!("seed_servo_17_move", out);
    });
}
