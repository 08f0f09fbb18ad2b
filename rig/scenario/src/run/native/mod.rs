//! Native boards as [`Board`](super::board::Board)s of the lockstep: a board's own state
//! machine from `board-logic` (what its image's interrupts and idle loop drive) run on the
//! rig's virtual clock, no QEMU. Each speaks on the same three lines as its QEMU image, so the
//! world around it (the bus, the AX-12 servos, the I/O link to the plant) is the same:
//! - the bus: each byte is handed to the logic at the end of its stop bit; an answer goes on
//!   the wire the declared `answer_delay_ns` after the question's end (the image's own
//!   processing time, which a native board cannot count);
//! - the I/O link: `Hello` at boot, then what the board drives, and what the rig sends read
//!   back;
//! - the image's 1 kHz tick: the idle loop's periodic pass.
//!
//! [`mf`] is the MF board, [`power`] the power board, [`ia`] the IA board (its bus master,
//! match lifecycle and strategy); [`Shell`] what they do alike. A native board has no defmt:
//! only the IA keeps a log (its match log, as the image's lines read); the report has no
//! firmware figures for the others.
use std::time::Duration;

use io_link::{BoardKind, FromBoard, ToBoard};
use rig_qemu::LogLine;
use run_format::report::{ClockFigures, Fate};

use super::board::{note_delivery, Board, Lines};
use super::qemu_line::{lock, Queue};

pub mod ia;
pub mod mf;
pub mod power;

/// A native board: its [`Shell`] and what its logic does with the lines; the rest of
/// [`Board`] is the same for every native board.
pub(super) trait Native {
    /// What it shares with every native board.
    fn shell(&self) -> &Shell;
    /// The same, to change.
    fn shell_mut(&mut self) -> &mut Shell;
    /// [`Board::deliver`].
    fn deliver(&mut self, figures: &mut ClockFigures);
    /// Its logic's periodic work up to `t_ns` (the shell then parks it there).
    fn run_to(&mut self, t_ns: u64);
    /// When its periodic work next does something (ns): [`Board::next_event_ns`].
    fn next_event(&self) -> u64;
    /// The log it kept, if it keeps one (the IA's match log), at the end of the run.
    fn logs(&mut self) -> Option<Vec<LogLine>> {
        None
    }
}

impl<T: Native> Board for T {
    fn name(&self) -> &str {
        &self.shell().name
    }

    fn address(&self) -> u8 {
        self.shell().address
    }

    fn lines(&self) -> &Lines {
        &self.shell().lines
    }

    fn collect_tx(&mut self) {
        // Everything it sends is stamped onto its lines when it decides it (in `deliver` and
        // `grant`); only the boot `Hello` is left.
        self.shell_mut().hello();
    }

    fn deliver(&mut self, figures: &mut ClockFigures) {
        Native::deliver(self, figures);
    }

    fn next_event_ns(&self) -> Option<u64> {
        Some(self.next_event())
    }

    fn grant(&mut self, t_ns: u64) {
        self.run_to(t_ns);
        self.shell_mut().now_ns = t_ns;
    }

    fn wait(&mut self, _stuck_after: Duration) -> Result<(), Fate> {
        // It ran to its grant inside `grant`.
        Ok(())
    }

    fn count(&mut self, _figures: &mut ClockFigures) {}

    fn finish(mut self: Box<Self>) -> Option<Vec<LogLine>> {
        self.logs()
    }
}

/// The image's tick: its idle loop runs at least this often (ns).
pub(super) const TICK_NS: u64 = 1_000_000;

/// One UART's transmit side: bytes go out back to back from when it is free.
pub(super) struct Tx {
    char_ns: u64,
    free_ns: u64,
}

impl Tx {
    pub(super) fn new(baud: u32) -> Tx {
        Tx {
            char_ns: bus_protocol::LineConfig::with_baud(baud).char_time_ns(),
            free_ns: 0,
        }
    }

    /// Stamps `bytes` from `at_ns` (or when the UART is free) onto `line`'s queue.
    pub(super) fn send(&mut self, line: &Queue, at_ns: u64, bytes: &[u8]) {
        let mut q = lock(line);
        let mut t = at_ns.max(self.free_ns);
        for &b in bytes {
            q.tx.push_back((t, b));
            t += self.char_ns;
        }
        self.free_ns = t;
    }
}

/// What every native board does alike: its name, address and lines, its bus answers after the
/// declared delay, its I/O link.
pub(super) struct Shell {
    pub name: String,
    pub address: u8,
    pub lines: Lines,
    kind: BoardKind,
    pub answer_delay_ns: u64,
    /// Where it is parked (ns).
    pub now_ns: u64,
    bus_tx: Tx,
    link_tx: Tx,
    link_rx: io_link::Decoder<ToBoard>,
    said_hello: bool,
}

impl Shell {
    /// A board of `kind` named `name` at `address`, answering `answer_delay_ns` after each
    /// question; its bus at `bus_baud`, its link at `aux_baud`.
    pub(super) fn new(
        name: &str,
        kind: BoardKind,
        address: u8,
        answer_delay_ns: u64,
        bus_baud: u32,
        aux_baud: u32,
    ) -> Shell {
        Shell {
            name: name.to_string(),
            address,
            lines: Default::default(),
            kind,
            answer_delay_ns,
            now_ns: 0,
            bus_tx: Tx::new(bus_baud),
            link_tx: Tx::new(aux_baud),
            link_rx: io_link::Decoder::new(),
            said_hello: false,
        }
    }

    /// `msg` on the I/O link from `at_ns`.
    pub(super) fn link_send(&mut self, at_ns: u64, msg: &FromBoard) {
        let mut buf = [0u8; io_link::MAX_FRAME];
        match io_link::encode(msg, &mut buf) {
            Ok(frame) => self.link_tx.send(&self.lines[2], at_ns, frame),
            Err(e) => tracing::warn!(board = %self.name, "I/O link: {e}"),
        }
    }

    /// The boot `Hello`, once.
    pub(super) fn hello(&mut self) {
        if !self.said_hello {
            self.said_hello = true;
            let kind = self.kind;
            self.link_send(self.now_ns, &FromBoard::Hello { kind });
        }
    }

    /// Hands the bus bytes delivered since the last call to `on_byte` (byte, µs of its stop
    /// bit's end); each answer it returns goes on the wire the declared delay after that end.
    pub(super) fn deliver_bus(
        &mut self,
        figures: &mut ClockFigures,
        mut on_byte: impl FnMut(u8, u64) -> Option<board_logic::slave::Answer>,
    ) {
        let bus = std::mem::take(&mut lock(&self.lines[0]).rx);
        note_delivery(figures, self.now_ns, &bus);
        for (byte, end_ns) in bus {
            if let Some(answer) = on_byte(byte, end_ns / 1000) {
                self.bus_tx
                    .send(&self.lines[0], end_ns + self.answer_delay_ns, &answer);
            }
        }
    }

    /// The bus bytes delivered since the last call (byte, end of its stop bit, ns), for a
    /// board that does more with them than answer (the IA's master).
    pub(super) fn take_bus(&mut self, figures: &mut ClockFigures) -> Vec<(u8, u64)> {
        let bus = std::mem::take(&mut lock(&self.lines[0]).rx);
        note_delivery(figures, self.now_ns, &bus);
        bus
    }

    /// `bytes` on the bus from `at_ns`.
    pub(super) fn send_bus(&mut self, at_ns: u64, bytes: &[u8]) {
        self.bus_tx.send(&self.lines[0], at_ns, bytes);
    }

    /// The rig's I/O-link messages delivered since the last call, each with the end of its
    /// last byte (ns).
    pub(super) fn deliver_link(&mut self, figures: &mut ClockFigures) -> Vec<(ToBoard, u64)> {
        let link = std::mem::take(&mut lock(&self.lines[2]).rx);
        note_delivery(figures, self.now_ns, &link);
        let mut out = Vec::new();
        for (byte, end_ns) in link {
            match self.link_rx.push(byte) {
                Some(Ok(msg)) => out.push((msg, end_ns)),
                Some(Err(e)) => tracing::warn!(board = %self.name, "I/O link: {e}"),
                None => {}
            }
        }
        out
    }
}
