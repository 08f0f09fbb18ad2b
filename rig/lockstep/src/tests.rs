//! The barrier protocol with a thread playing the plugin.
use super::*;

/// A fake vCPU: parks at each horizon, "executes" up to it (overshooting by `overshoot_ns`)
/// and transmits one byte per microsecond of guest time on UART `t % 3`.
fn fake_vcpu(path: String, overshoot_ns: u64) -> std::thread::JoinHandle<Vec<Grant>> {
    std::thread::spawn(move || {
        let mut port = PluginPort::new(Region::open(&path).expect("open"), 4);
        let mut now = 0u64;
        let mut grants = Vec::new();
        while let Some(g) = port.park(now) {
            grants.push(g);
            while now < g.horizon_ns {
                now += 1_000;
                port.push_tx(now, ((now / 1000) % 3) as u32, (now / 1000) as u8);
            }
            now += overshoot_ns;
        }
        port.exit();
        grants
    })
}

#[test]
fn grants_park_and_carry_stamped_bytes_in_order() {
    let mut rig = RigPort::new(std::sync::Arc::new(Region::create("test").expect("create")));
    let vcpu = fake_vcpu(rig.path(), 8);
    let wait = |rig: &RigPort| rig.wait_parked(|_| true).expect("parks");
    wait(&rig);
    assert!(rig.attached());
    assert_eq!(rig.now_ns(), 0);
    let mut bytes = Vec::new();
    let mut horizon = 0;
    for k in 1..=100u64 {
        horizon = k * 10_000;
        rig.grant(horizon, (k % 4) as u32);
        wait(&rig);
        assert!(
            rig.now_ns() >= horizon,
            "parked at {} before {horizon}",
            rig.now_ns()
        );
        rig.drain_tx(&mut bytes);
        assert!(bytes.iter().all(|b| b.t_ns <= rig.now_ns()));
    }
    rig.release();
    let grants = vcpu.join().expect("vcpu thread");
    assert!(rig.exited());
    assert_eq!(grants.len(), 100);
    assert_eq!(grants[41].horizon_ns, 420_000);
    assert_eq!(grants[41].sync_mask, 42 % 4);
    // One byte per µs up to the last horizon, each stamped, in order, none dropped.
    assert_eq!(bytes.len() as u64, horizon / 1000);
    assert!(bytes.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
    assert_eq!(bytes[6].t_ns, 7_000);
    assert_eq!(bytes[6].uart, 1);
    assert_eq!(rig.counters().tx_dropped, 0);
}

#[test]
fn a_full_ring_counts_dropped_bytes_instead_of_blocking() {
    let mut rig = RigPort::new(std::sync::Arc::new(Region::create("full").expect("create")));
    let vcpu = fake_vcpu(rig.path(), 0);
    rig.wait_parked(|_| true).expect("parks");
    // 5000 µs of guest time = 5000 bytes into a 4096-entry ring that nobody drains.
    rig.grant(5_000_000, 0);
    rig.wait_parked(|_| true).expect("parks");
    assert_eq!(rig.counters().tx_dropped, 5_000 - layout::TX_RING as u64);
    let mut bytes = Vec::new();
    rig.drain_tx(&mut bytes);
    assert_eq!(bytes.len(), layout::TX_RING);
    rig.release();
    vcpu.join().expect("vcpu thread");
}

#[test]
fn a_region_of_another_build_is_refused_with_the_fix() {
    let path = std::env::temp_dir().join(format!("lockstep-foreign-{}", std::process::id()));
    std::fs::write(&path, vec![0u8; layout::REGION_SIZE]).expect("write");
    let err = Region::open(path.to_str().expect("utf-8")).expect_err("foreign");
    let _ = std::fs::remove_file(&path);
    assert!(err.to_string().contains("rebuild both"), "{err}");
}

#[test]
fn waiting_gives_up_when_the_check_says_so() {
    let r = spin::wait_until(
        || false,
        |elapsed| elapsed < std::time::Duration::from_millis(5),
    );
    let elapsed = r.expect_err("never ready");
    assert!(elapsed >= std::time::Duration::from_millis(5));
}

#[test]
fn a_long_wait_sleeps_and_the_grant_wakes_it() {
    let mut rig = RigPort::new(std::sync::Arc::new(
        Region::create("sleep").expect("create"),
    ));
    rig.set_sleep_after(Some(spin::YIELD_WINDOW));
    let vcpu = fake_vcpu(rig.path(), 0);
    rig.wait_parked(|_| true).expect("parks");
    // Leave the vCPU parked long enough to fall asleep, then grant: it must wake and park.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let before = std::time::Instant::now();
    rig.grant(10_000, 0);
    rig.wait_parked(|_| true).expect("parks again");
    assert!(before.elapsed() < std::time::Duration::from_millis(500));
    assert_eq!(rig.now_ns(), 10_000);
    rig.release();
    vcpu.join().expect("vcpu thread");
    assert!(
        rig.counters().sleeps >= 1,
        "the wait slept: {:?}",
        rig.counters()
    );
}

#[test]
fn an_asleep_park_says_when_the_board_wakes() {
    let mut rig = RigPort::new(std::sync::Arc::new(Region::create("test").expect("create")));
    let path = rig.path();
    let vcpu = std::thread::spawn(move || {
        let mut port = PluginPort::new(Region::open(&path).expect("open"), 4);
        port.set_sleep_capable(true);
        let g = port.park(0).expect("first grant");
        // Asleep from 3 µs, its own timer at 1 ms.
        let g2 = port
            .park_asleep(g.horizon_ns, 1_000_000)
            .expect("second grant");
        port.count_nap(g2.horizon_ns - 3_000);
        let _ = port.park(g2.horizon_ns);
        port.exit();
    });
    rig.wait_parked(|_| true).expect("parks");
    assert!(rig.sleep_capable());
    assert_eq!(rig.asleep_until(), None);
    rig.grant(3_000, 0);
    rig.wait_parked(|_| true).expect("parks asleep");
    assert_eq!(rig.asleep_until(), Some(1_000_000));
    assert_eq!(rig.now_ns(), 3_000);
    rig.grant(1_000_000, 0);
    rig.wait_parked(|_| true).expect("parks awake");
    assert_eq!(rig.asleep_until(), None, "a running park clears it");
    rig.release();
    vcpu.join().expect("vcpu thread");
    let c = rig.counters();
    assert_eq!((c.naps, c.slept_ns), (1, 997_000));
}

#[test]
fn bytes_staged_for_a_sleeping_board_go_with_the_grant() {
    let mut rig = RigPort::new(std::sync::Arc::new(Region::create("test").expect("create")));
    let path = rig.path();
    let vcpu = std::thread::spawn(move || {
        let mut port = PluginPort::new(Region::open(&path).expect("open"), 4);
        port.park_asleep(0, 1_000).expect("grant");
        let got = [0, 1, 2].map(|u| port.staged_rx(u).to_vec());
        let _ = port.park(5_000);
        got
    });
    rig.wait_parked(|_| true).expect("parks");
    rig.clear_staged();
    // More than a FIFO's worth: the rest comes back for a later turn.
    let bytes: Vec<u8> = (0..20).collect();
    let left = rig.stage_rx(2, &bytes[..10]);
    assert!(left.is_empty());
    let left = rig.stage_rx(2, &bytes[10..]);
    assert_eq!(left, &bytes[16..]);
    rig.grant(5_000, 0);
    rig.wait_parked(|_| true).expect("parks again");
    rig.release();
    let got = vcpu.join().expect("vcpu thread");
    assert_eq!(got[0], Vec::<u8>::new());
    assert_eq!(got[1], Vec::<u8>::new());
    assert_eq!(got[2], bytes[..16].to_vec());
}
