//! The worst A* query on the 50 mm grid of the real table: the one the benches measure.
use pathfinding::{table2015, Cell, PlanError, Planner50, Point, Resolution};

fn free_cells(map: &pathfinding::Map) -> Vec<Point> {
    (0..40u16)
        .flat_map(|y| (0..60u16).map(move |x| Cell { x, y }))
        .filter(|&c| !map.is_blocked(c))
        .map(|c| map.centre(c))
        .collect()
}

/// Cells reachable from `start` by the planner's moves (breadth first, independent code).
fn reachable_from(map: &pathfinding::Map, start: Cell) -> usize {
    let free = |x: i32, y: i32| {
        (0..60).contains(&x)
            && (0..40).contains(&y)
            && !map.is_blocked(Cell {
                x: x as u16,
                y: y as u16,
            })
    };
    let mut seen = vec![false; 2400];
    let mut queue = std::collections::VecDeque::from([(i32::from(start.x), i32::from(start.y))]);
    seen[usize::from(start.x) + 60 * usize::from(start.y)] = true;
    let mut n = 0;
    while let Some((x, y)) = queue.pop_front() {
        n += 1;
        for dx in -1..=1 {
            for dy in -1..=1 {
                let (nx, ny) = (x + dx, y + dy);
                if !free(nx, ny) || (dx != 0 && dy != 0 && (!free(x + dx, y) || !free(x, y + dy))) {
                    continue;
                }
                let i = (nx + 60 * ny) as usize;
                if !seen[i] {
                    seen[i] = true;
                    queue.push_back((nx, ny));
                }
            }
        }
    }
    n
}

/// Tries free cell centres (stride 4) as starts against free cell centres (stride 5) as
/// targets, without opponent, and returns the query that expands the most cells.
fn worst_reachable() -> (u16, Point, Point) {
    let map = table2015::map(Resolution::Mm50, 150).unwrap();
    let mut planner: Box<Planner50> = Box::new(Planner50::new());
    let free = free_cells(&map);
    let mut best = (0, Point::default(), Point::default());
    for (i, &from) in free.iter().enumerate().step_by(4) {
        for &to in free.iter().skip(i % 5).step_by(5) {
            let plan = planner
                .plan(&map, from, to)
                .expect("the free table is connected");
            if plan.expanded > best.0 {
                best = (plan.expanded, from, to);
            }
        }
    }
    best
}

#[test]
fn the_benched_query_expands_every_reachable_cell() {
    let q = table2015::WORST_50MM;
    let mut map = table2015::map(Resolution::Mm50, 150).unwrap();
    let free_without = free_cells(&map).len();
    map.set_opponents(&[q.opponent]).unwrap();
    let mut planner: Box<Planner50> = Box::new(Planner50::new());
    let err = planner.plan(&map, q.from, q.to).unwrap_err();
    assert_eq!(
        err,
        PlanError::NoPath {
            from: q.from,
            to: q.to
        }
    );
    let expanded = usize::from(planner.expanded());
    let free_with = free_cells(&map).len();
    // Everything reachable is expanded: all free cells but the start zone's pocket.
    let reachable = reachable_from(&map, map.cell_of(q.from).unwrap());
    assert_eq!(expanded, reachable);
    assert!(
        reachable * 10 >= free_with * 8,
        "{reachable} of {free_with}"
    );
    let (reachable_worst, from, to) = worst_reachable();
    eprintln!(
        "free cells {free_without} ({free_with} with the opponent); unreachable query expands \
         {expanded}; worst reachable sample {from:?} -> {to:?} expands {reachable_worst}"
    );
    assert!(expanded > usize::from(reachable_worst));
}

/// A planner made in zeroed memory (`Planner::init_zeroed`, as the IA image places it in a RAM
/// bank the start-up code does not clear, here over garbage) plans as a new one does.
#[test]
fn a_planner_zeroed_in_place_plans_as_a_new_one() {
    let map = table2015::map(Resolution::Mm50, 150).unwrap();
    let mut slot = Box::new(std::mem::MaybeUninit::<Planner50>::uninit());
    // SAFETY: bytes written over the slot's memory, which `init_zeroed` then overwrites.
    unsafe { slot.as_mut_ptr().write_bytes(0xA5, 1) };
    let zeroed = Planner50::init_zeroed(&mut slot);
    let mut fresh = Box::new(Planner50::new());
    let q = table2015::WORST_50MM;
    let (a, b) = (
        zeroed.plan(&map, q.from, q.to),
        fresh.plan(&map, q.from, q.to),
    );
    assert_eq!(a, b);
    let (from, to) = (Point::new(300, 1000), Point::new(2500, 300));
    assert_eq!(zeroed.plan(&map, from, to), fresh.plan(&map, from, to));
    assert!(zeroed.plan(&map, from, to).is_ok());
}
