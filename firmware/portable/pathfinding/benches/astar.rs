//! Host A* figures on the real 2015 table (for comparison with the Cortex-M3 figure measured
//! by `firmware/astar-bench`): the worst query found by `tests/worst_case.rs`, a typical one,
//! and a whole-table flood.
use criterion::{criterion_group, criterion_main, Criterion};
use pathfinding::{table2015, Planner, Planner100, Planner50, Point, Resolution};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let map50 = table2015::map(Resolution::Mm50, 150).unwrap();
    let map100 = table2015::map(Resolution::Mm100, 150).unwrap();
    let mut p50: Box<Planner50> = Box::new(Planner::new());
    let mut p100: Box<Planner100> = Box::new(Planner::new());
    let q = table2015::WORST_50MM;
    let (from, to) = (q.from, q.to);
    let mut map50w = map50.clone();
    map50w.set_opponents(&[q.opponent]).unwrap();
    let mut map100w = map100.clone();
    map100w.set_opponents(&[q.opponent]).unwrap();
    c.bench_function("astar_50mm_worst", |b| {
        b.iter(|| p50.plan(&map50w, black_box(from), black_box(to)))
    });
    let (start, stand) = (Point::new(200, 1000), Point::new(1300, 600));
    c.bench_function("astar_50mm_start_to_stand", |b| {
        b.iter(|| p50.plan(&map50, black_box(start), black_box(stand)))
    });
    c.bench_function("flood_50mm", |b| {
        b.iter(|| p50.flood(&map50, black_box(start)))
    });
    c.bench_function("astar_100mm_worst", |b| {
        b.iter(|| p100.plan(&map100w, black_box(from), black_box(to)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
