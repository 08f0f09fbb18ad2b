//! The cost of one barrier round trip (grant, the other side parks again) between two
//! threads through the shared region: the floor of every quantum of a lockstep run.
use criterion::{criterion_group, criterion_main, Criterion};
use lockstep::{PluginPort, Region, RigPort};

fn barrier(c: &mut Criterion) {
    let mut rig = RigPort::new(std::sync::Arc::new(
        Region::create("bench").expect("create"),
    ));
    let path = rig.path();
    let vcpu = std::thread::spawn(move || {
        let mut port = PluginPort::new(Region::open(&path).expect("open"), 4);
        let mut now = 0;
        while let Some(g) = port.park(now) {
            now = g.horizon_ns;
        }
    });
    rig.wait_parked(|_| true).expect("parks");
    let mut horizon = 0;
    c.bench_function("barrier round trip", |b| {
        b.iter(|| {
            horizon += 10_000;
            rig.grant(horizon, 0);
            rig.wait_parked(|_| true).expect("parks");
        })
    });
    rig.release();
    vcpu.join().expect("vcpu thread");
}

criterion_group!(benches, barrier);
criterion_main!(benches);
