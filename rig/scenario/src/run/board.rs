//! A board in the lockstep: what the coordinator ([`super::lockstep_loop`]) asks of any board
//! whose time it owns. A QEMU guest under the lockstep plugin ([`super::qemu_board`]) is one;
//! a board built for the host from the same firmware crates (issue 21's native boards) is the
//! next, and adding it touches one file: its `impl Board`. The coordinator owns time (as
//! BabbleSim's Phy): a board runs only as far as it is granted and parks there.
//!
//! The emulated boards of the world (the IA, servos, the plant) are not `Board`s: they are
//! nodes of the world's lines (`bus_hub::BusNode`), stepped by the world itself at the exact
//! time of each event, so they never need a grant.
use std::time::Duration;

use rig_qemu::LogLine;

use super::qemu_line::{lock, Queue};
use run_format::report::{ClockFigures, Fate};

/// The queues of a board's three UARTs, in QEMU's `-serial` order: the RS485 bus, its AX-12
/// bus, its I/O link. The world's node for each line ([`super::qemu_line::QemuLine`]) shares
/// the queue.
pub type Lines = [Queue; 3];

/// A board whose time the coordinator owns. Every call but [`Board::grant`] and
/// [`Board::wait`] is made while the board is parked.
pub trait Board {
    /// Its spec node's name.
    fn name(&self) -> &str;
    /// Its bus address.
    fn address(&self) -> u8;
    /// Its lines' queues.
    fn lines(&self) -> &Lines;
    /// Moves what it transmitted up to where it parked onto its lines' `tx` queues, each byte
    /// stamped with its own time.
    fn collect_tx(&mut self);
    /// Hands it what its lines delivered (their `rx` queues), before it runs on; counts into
    /// `figures` (bytes injected, how late the worst one came).
    fn deliver(&mut self, figures: &mut ClockFigures);
    /// When it will next act on its own (send a byte, drive an output) if nothing reaches it
    /// before, ns; `None` when it cannot say (a QEMU guest: any instruction may transmit).
    /// When every board can say, the coordinator steps from event to event instead of by
    /// the quantum: nothing is delivered later for it.
    fn next_event_ns(&self) -> Option<u64> {
        None
    }
    /// Parked asleep (in `wfi`): where it parked and when its own timer wakes it (ns). A board
    /// asleep need not cross every barrier: it cannot act before it wakes or a byte reaches it,
    /// so the coordinator leaves it parked (behind the others) until then.
    fn asleep(&self) -> Option<(u64, u64)> {
        None
    }
    /// Whether it idles in `wfi` with the rig's clock following its sleeps (its I/O link then
    /// tells it so before its straps).
    fn sleeps(&self) -> bool {
        false
    }
    /// Host CPU time its process has used so far, ns, when it has a process of its own.
    fn cpu_ns(&self) -> Option<u64> {
        None
    }
    /// Lets it run until `t_ns` of the one clock.
    fn grant(&mut self, t_ns: u64);
    /// Waits until it parks at its grant; its fate if it never will (it died, or it stalled
    /// for `stuck_after` of wall time and was stopped).
    fn wait(&mut self, stuck_after: Duration) -> Result<(), Fate>;
    /// After the run: adds its counters (overruns, drops, waits) to `figures`.
    fn count(&mut self, figures: &mut ClockFigures);
    /// Stops it; its whole log, when the rig can read one.
    fn finish(self: Box<Self>) -> Option<Vec<LogLine>>;
}

/// Counts bytes handed to a board parked at `now_ns` (their wire ends in `rx`) into
/// `figures`: how many, and how late the latest one came.
pub fn note_delivery(figures: &mut ClockFigures, now_ns: u64, rx: &[(u8, u64)]) {
    for &(_, end_ns) in rx {
        figures.delivery_error_max_ns = figures
            .delivery_error_max_ns
            .max(Some(now_ns.saturating_sub(end_ns)));
    }
    figures.injected_bytes += rx.len() as u64;
}

/// A board and what became of it.
pub struct Seat {
    /// The board.
    pub board: Box<dyn Board>,
    /// Set when it left the run early; it is then never called again but to finish.
    pub fate: Option<Fate>,
}

impl Seat {
    /// A board still in the run.
    pub fn new(board: Box<dyn Board>) -> Seat {
        Seat { board, fate: None }
    }

    /// Whether it is still in the run.
    pub fn live(&self) -> bool {
        self.fate.is_none()
    }

    /// Takes it out of the run: its lines' nodes leave their wires saying why.
    pub fn leave(&mut self, fate: Fate) {
        let why = format!("{fate:?}");
        for q in self.board.lines() {
            lock(q).gone = Some(why.clone());
        }
        self.fate = Some(fate);
    }
}
