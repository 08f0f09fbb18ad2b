//! One plant step on the host: the chassis advanced by one integration sub-step (50 µs:
//! motors, body, walls, encoder wheels) and by one 2 ms control period (40 sub-steps), motors
//! driven.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use emulators::chassis::{Chassis, ChassisConfig, GroundPose};

fn bench_advance(c: &mut Criterion, name: &str, advance_us: u64) {
    let start = GroundPose {
        x_mm: 1500.0,
        y_mm: 1000.0,
        theta_rad: 0.0,
    };
    let mut chassis = Chassis::new(ChassisConfig::default(), start);
    let mut now = 0u64;
    chassis.step(now);
    let mut i = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            // A slow circle that stays on the table, re-centred now and then.
            i += 1;
            if i % 2_000 == 0 {
                chassis = Chassis::new(ChassisConfig::default(), start);
                chassis.step(now);
            }
            chassis.set_duty(black_box(0.3), black_box(0.35));
            now += advance_us;
            chassis.step(black_box(now));
            chassis.encoder_counts()
        })
    });
}

fn plant_step(c: &mut Criterion) {
    bench_advance(c, "chassis sub-step (50 us)", 50);
    bench_advance(c, "chassis control period (2 ms = 40 sub-steps)", 2_000);
}

criterion_group!(benches, plant_step);
criterion_main!(benches);
