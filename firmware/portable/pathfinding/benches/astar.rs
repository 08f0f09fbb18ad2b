//! Host A* figures on the real 2015 table, the same queries as the Cortex-M3 bench
//! (`firmware/astar-bench`): the worst query (an unreachable target: every reachable cell
//! expanded), the former worst query, the worst reachable one `tests/worst_case.rs` samples,
//! a typical one, and whole-table floods.
use criterion::{criterion_group, criterion_main, Criterion};
use pathfinding::{table2015, Planner, Planner100, Planner50, Point, Resolution};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let map50 = table2015::map(Resolution::Mm50, 150).unwrap();
    let map100 = table2015::map(Resolution::Mm100, 150).unwrap();
    let mut p50: Box<Planner50> = Box::new(Planner::new());
    let mut p100: Box<Planner100> = Box::new(Planner::new());
    let q = table2015::WORST_50MM;
    let mut map50w = map50.clone();
    map50w.set_opponents(&[q.opponent]).unwrap();
    c.bench_function("astar_50mm_worst_unreachable", |b| {
        b.iter(|| p50.plan(&map50w, black_box(q.from), black_box(q.to)))
    });
    // The worst query before `WORST_50MM` was the worst of a scan: a 150 mm opponent in the
    // start zone's mouth, 1026 cells expanded.
    let mut map50m = map50.clone();
    map50m
        .set_opponents(&[pathfinding::Circle::new(Point::new(560, 1000), 150)])
        .unwrap();
    c.bench_function("astar_50mm_unreachable_zone_mouth", |b| {
        b.iter(|| p50.plan(&map50m, black_box(q.from), black_box(q.to)))
    });
    let (a, z) = (Point::new(175, 175), Point::new(2375, 1825));
    c.bench_function("astar_50mm_worst_reachable", |b| {
        b.iter(|| p50.plan(&map50, black_box(a), black_box(z)))
    });
    let (start, stand) = (Point::new(200, 1000), Point::new(1300, 600));
    c.bench_function("astar_50mm_start_to_stand", |b| {
        b.iter(|| p50.plan(&map50, black_box(start), black_box(stand)))
    });
    c.bench_function("flood_50mm", |b| {
        b.iter(|| p50.flood(&map50, black_box(start)))
    });
    c.bench_function("flood_100mm", |b| {
        b.iter(|| p100.flood(&map100, black_box(Point::new(2800, 200))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
