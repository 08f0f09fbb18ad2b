//! One plant step on the host: the chassis advanced by one 1 ms control period (20 sub-steps
//! of 50 µs: motors, body, walls, encoder wheels), motors driven.
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use emulators::chassis::{Chassis, ChassisConfig, GroundPose};

fn plant_step(c: &mut Criterion) {
    let start = GroundPose {
        x_mm: 1500.0,
        y_mm: 1000.0,
        theta_rad: 0.0,
    };
    let mut chassis = Chassis::new(ChassisConfig::default(), start);
    let mut now = 0u64;
    chassis.step(now);
    let mut i = 0u64;
    c.bench_function("chassis step (1 ms = 20 sub-steps)", |b| {
        b.iter(|| {
            // A slow circle that stays on the table, re-centred now and then.
            i += 1;
            if i % 20_000 == 0 {
                chassis = Chassis::new(ChassisConfig::default(), start);
                chassis.step(now);
            }
            chassis.set_duty(black_box(0.3), black_box(0.35));
            now += 1000;
            chassis.step(black_box(now));
            chassis.encoder_counts()
        })
    });
}

criterion_group!(benches, plant_step);
criterion_main!(benches);
