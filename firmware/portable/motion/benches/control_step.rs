//! One control step on the host: odometry, outer loops, wheel loops, state checks, while a
//! `Goto` is in progress (curving toward the target: every branch that costs is taken).
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use motion::{Config, Controller, Order, Pose};

fn control_step(c: &mut Criterion) {
    let mut ctl = Controller::new(Config::DEFAULT).expect("default config is valid");
    ctl.set_pose(Pose::new(1000.0, 700.0, 0.0));
    ctl.command(Order::Goto {
        x_mm: 2000.0,
        y_mm: 900.0,
    })
    .expect("target on the table");
    // Synthetic counts: both wheels forward ~0.4 m/s, the right one slightly faster.
    let (mut l, mut r) = (0i32, 0i32);
    c.bench_function("motion control step (goto, curving)", |b| {
        b.iter(|| {
            l = l.wrapping_add(33);
            r = r.wrapping_add(34);
            let d = ctl.step(black_box(l), black_box(r));
            // Keep the order alive: a blocked controller would skip the loops.
            if !matches!(ctl.state(), motion::MotionState::Moving) {
                ctl.command(Order::Goto {
                    x_mm: 2000.0,
                    y_mm: 900.0,
                })
                .ok();
            }
            d
        })
    });
}

criterion_group!(benches, control_step);
criterion_main!(benches);
