//! The coordinator with fake boards ([`FakeBoard`]): time is stepped by the loop alone, no
//! QEMU, so what it promises (bytes on the wire at their own times, delivered while the
//! receiver is parked, never late; a board that fails leaves its lines) is checked by hand.
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bus_hub::ManualClock;
use rig_qemu::LogLine;
use run_format::report::{ClockFigures, Fate};

use super::{run, Coordination, End};
use crate::plant::Plant;
use crate::run::board::{Board, Lines, Seat};
use crate::run::qemu_line::{lock, QemuLine};
use crate::run::setup::wire;
use crate::run::world::World;

/// What a fake board saw, shared with the test.
#[derive(Default)]
struct Seen {
    /// (byte, wire end ns, the board's time when it was handed over).
    got: Vec<(u8, u64, u64)>,
    /// Every grant.
    grants: Vec<u64>,
}

/// A board that sends `script` bytes at their times on its bus UART and parks exactly where it
/// is granted; `dies_at`: from this grant on it never parks again.
struct FakeBoard {
    name: String,
    lines: Lines,
    now_ns: u64,
    script: Vec<(u64, u8)>,
    dies_at: Option<u64>,
    seen: Arc<Mutex<Seen>>,
}

impl FakeBoard {
    fn new(name: &str, script: &[(u64, u8)], dies_at: Option<u64>) -> (Self, Arc<Mutex<Seen>>) {
        let seen = Arc::new(Mutex::new(Seen::default()));
        let board = FakeBoard {
            name: name.into(),
            lines: Default::default(),
            now_ns: 0,
            script: script.to_vec(),
            dies_at,
            seen: seen.clone(),
        };
        (board, seen)
    }
}

impl Board for FakeBoard {
    fn name(&self) -> &str {
        &self.name
    }
    fn address(&self) -> u8 {
        1
    }
    fn lines(&self) -> &Lines {
        &self.lines
    }
    fn collect_tx(&mut self) {
        let now = self.now_ns;
        let (due, later): (Vec<_>, Vec<_>) = self.script.iter().partition(|(t, _)| *t <= now);
        self.script = later;
        lock(&self.lines[0]).tx.extend(due);
    }
    fn deliver(&mut self, figures: &mut ClockFigures) {
        let rx = std::mem::take(&mut lock(&self.lines[0]).rx);
        figures.injected_bytes += rx.len() as u64;
        let mut seen = self.seen.lock().unwrap();
        seen.got
            .extend(rx.into_iter().map(|(byte, end)| (byte, end, self.now_ns)));
    }
    fn grant(&mut self, t_ns: u64) {
        self.seen.lock().unwrap().grants.push(t_ns);
        if self.dies_at.is_none_or(|d| t_ns < d) {
            self.now_ns = t_ns;
        }
    }
    fn wait(&mut self, _stuck_after: Duration) -> Result<(), Fate> {
        match self.dies_at {
            Some(d) if self.now_ns < *self.seen.lock().unwrap().grants.last().unwrap() => {
                Err(Fate::Died {
                    at_ns: self.now_ns.min(d),
                    status: "exit 1".into(),
                })
            }
            _ => Ok(()),
        }
    }
    fn count(&mut self, _figures: &mut ClockFigures) {}
    fn finish(self: Box<Self>) -> Option<Vec<LogLine>> {
        None
    }
}

/// Two fake boards on a 1 Mbaud bus; runs until `until_ns`.
fn bus_of(seats: &mut [Seat], until_ns: u64) -> (World, End, ClockFigures) {
    let clock = ManualClock::new();
    let mut world = World::new(clock.clone(), Arc::new(Mutex::new(Plant::new(&[]))));
    let nodes = seats
        .iter()
        .map(|s| {
            Box::new(QemuLine::new(s.board.name(), s.board.lines()[0].clone()))
                as Box<dyn bus_hub::BusNode>
        })
        .collect();
    world
        .wires
        .push(wire("bus".into(), 1_000_000, &clock, nodes).unwrap());
    let mut progress = |_| {};
    let (end, fig) = run(
        seats,
        &mut world,
        Coordination {
            quantum_ns: 10_000,
            protocol_lookahead: false,
            stuck_after: Duration::from_secs(1),
            interrupt: None,
            progress: &mut progress,
        },
        |w| w.now_ns() >= until_ns,
    );
    (world, end, fig)
}

#[test]
fn a_byte_goes_on_the_wire_at_its_time_and_is_delivered_parked_never_late() {
    let (a, _) = FakeBoard::new("a", &[(100_000, 0x55), (100_000, 0xAA)], None);
    let (b, seen_b) = FakeBoard::new("b", &[], None);
    let mut seats = vec![Seat::new(Box::new(a)), Seat::new(Box::new(b))];
    let (world, end, fig) = bus_of(&mut seats, 300_000);
    assert_eq!(end, End::Done);
    let bus = &world.wires[0];
    let starts: Vec<(u8, u64, u64)> = bus
        .events
        .iter()
        .map(|e| (e.byte, e.start_ns, e.end_ns))
        .collect();
    // One character is 10 µs at 1 Mbaud; the second follows the first back to back.
    assert_eq!(starts, [(0x55, 100_000, 110_000), (0xAA, 110_000, 120_000)]);
    let seen = seen_b.lock().unwrap();
    let got: Vec<(u8, u64)> = seen.got.iter().map(|&(b, e, _)| (b, e)).collect();
    assert_eq!(got, [(0x55, 110_000), (0xAA, 120_000)]);
    // Handed over at the end of its stop bit, not a step later.
    for &(byte, end_ns, board_ns) in &seen.got {
        assert_eq!(board_ns, end_ns, "{byte:#04x} handed over late");
    }
    assert_eq!(fig.injected_bytes, 2);
    // Every grant moved time on, at most one quantum.
    assert!(seen
        .grants
        .windows(2)
        .all(|w| w[1] > w[0] && w[1] - w[0] <= 10_000));
    assert!(seats.iter().all(Seat::live));
}

#[test]
fn a_board_that_dies_leaves_the_run_and_its_line_and_the_others_go_on() {
    let (a, seen_a) = FakeBoard::new("a", &[], Some(50_000));
    let (b, seen_b) = FakeBoard::new("b", &[(200_000, 0x42)], None);
    let mut seats = vec![Seat::new(Box::new(a)), Seat::new(Box::new(b))];
    let (world, _, _) = bus_of(&mut seats, 300_000);
    assert!(
        matches!(seats[0].fate, Some(Fate::Died { at_ns, .. }) if at_ns < 50_000),
        "{:?}",
        seats[0].fate
    );
    assert!(seats[1].live());
    // No grant after it died.
    assert!(seen_a.lock().unwrap().grants.iter().all(|&g| g <= 50_000));
    assert!(seen_b.lock().unwrap().grants.last().unwrap() >= &300_000);
    // Its node left the wire, saying why; b's byte still went out.
    let bus = &world.wires[0];
    assert!(!bus.node_events.is_empty());
    assert!(bus.events.iter().any(|e| e.byte == 0x42));
}
