//! One strategy selection on the host (the 2015 table, 50 mm grid, the whole action table
//! priced by one flood), for comparison with the Cortex-M3 figure.
use criterion::{criterion_group, criterion_main, Criterion};
use pathfinding::{table2015, Planner50, Resolution};
use std::hint::black_box;
use strategy::{game2015, Colour, Config, Robot, Strategy};

fn bench(c: &mut Criterion) {
    let map = table2015::map(Resolution::Mm50, 150).unwrap();
    let mut planner: Box<Planner50> = Box::new(Planner50::new());
    let mut s = Strategy::new(&game2015::ACTIONS, Config::new(Robot::Big, Colour::Yellow)).unwrap();
    c.bench_function("select_2015_50mm", |b| {
        b.iter(|| {
            s.select(
                black_box(1000),
                black_box(game2015::START),
                &map,
                &mut planner,
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
