//! An MF board boots under the lockstep plugin: it runs only as far as the rig grants, its
//! `Hello` on the I/O link arrives stamped with guest time, it takes its straps in virtual
//! time, and its own clock (defmt timestamps) agrees with the instruction clock.
use std::sync::Arc;
use std::time::Duration;

use rig_qemu::{BoardConfig, Firmware, LockstepIo, QemuBoard, Straps, Timing};

fn mf() -> Arc<Firmware> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../firmware/target/thumbv7m-none-eabi/release/mf");
    Arc::new(Firmware::load(&path).expect("MF image built (just firmware)"))
}

#[test]
fn mf_boots_in_lockstep_and_keeps_the_instruction_clock() {
    let config = BoardConfig {
        straps: Straps {
            address_switches: 3,
            jumpers: 0,
        },
        timing: Timing::Lockstep,
        ..BoardConfig::new("lockstep-mf")
    };
    let mut board = QemuBoard::spawn(mf(), &config).expect("QEMU starts with the plugin");
    let mut io = LockstepIo::take(&mut board).expect("lockstep I/O");
    let wait = |io: &LockstepIo| {
        io.port
            .wait_parked(|d| d < Duration::from_secs(10))
            .expect("the vCPU parks");
    };
    wait(&io);
    assert_eq!(
        io.port.now_ns(),
        0,
        "parked at time 0 before the first grant"
    );
    let mut tx = Vec::new();
    let mut decoder = io_link::Decoder::<io_link::FromBoard>::new();
    let mut hello_at = None;
    let mut horizon = 0u64;
    let mut sync = 0;
    // 300 ms of guest time in 10 µs quanta.
    while horizon < 300_000_000 {
        horizon += 10_000;
        io.port.grant(horizon, sync);
        wait(&io);
        assert!(io.port.now_ns() >= horizon);
        io.drain_sockets().expect("sockets");
        let before = tx.len();
        io.drain_tx(&mut tx);
        for e in &tx[before..] {
            assert!(e.t_ns <= io.port.now_ns() && e.t_ns + 10_200 > horizon);
            if e.uart == 2 {
                if let Some(Ok(io_link::FromBoard::Hello { .. })) = decoder.push(e.byte as u8) {
                    hello_at = Some(e.t_ns);
                    let mut buf = [0u8; io_link::MAX_FRAME];
                    let straps = io_link::ToBoard::Straps(config.straps);
                    let frame = io_link::encode(&straps, &mut buf).expect("fits");
                    io.inject(2, frame).expect("inject");
                }
            }
        }
        sync = io.settle().expect("QEMU takes the straps");
    }
    let hello_at = hello_at.expect("the board said Hello");
    assert!(hello_at < 50_000_000, "Hello at {hello_at} ns");
    // Every stamped byte also went through the chardev.
    let stamped = [0u32, 1, 2].map(|u| tx.iter().filter(|e| e.uart == u).count() as u64);
    assert_eq!(stamped, io.socket_tx());
    let c = io.port.counters();
    assert_eq!(c.tx_dropped, 0);
    assert_eq!(
        c.wfi, 0,
        "told nothing, the QEMU board layer idles without wfi"
    );
    drop(io);
    board.stop();
    let mut lines = Vec::new();
    while let Ok(l) = board.logs().recv_timeout(Duration::from_millis(200)) {
        lines.push(l);
    }
    let boot = lines
        .iter()
        .find(|l| l.message.starts_with("boot "))
        .unwrap_or_else(|| panic!("no boot line: {lines:#?}"));
    assert!(boot.message.contains("address=3"), "{}", boot.message);
    // The guest's own clock is the instruction clock: the boot line comes after the Hello
    // (in guest µs) and within the granted time.
    let t = boot.guest_us.expect("timestamped");
    assert!(
        t * 1000 >= hello_at && t * 1000 <= horizon,
        "boot at {t} µs, hello at {hello_at} ns"
    );
}
