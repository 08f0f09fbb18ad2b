//! The IA board's bus master: discovery, round-robin polling in cycles, answer windows,
//! retries, absent and returning boards, and a queue of orders sent between exchanges. See
//! the [crate documentation](crate#bus-master-master) for the product rules this implements.
//!
//! Split by concern: [`Master`] and its public types here; the receive path (decode, match
//! answers to the open exchange, presence) in `rx`, the send path (deadlines, discovery,
//! cycles, orders) in `schedule`.

use bus_protocol::{Address, DecodeError, Decoder, EncodeError, Frame, LineConfig, MAX_FRAME};
use heapless::{Deque, Vec};

mod rx;
mod schedule;

use schedule::next_cycle_start;

#[cfg(test)]
mod tests;

/// Most boards a master watches: the 15 MF addresses and the power board.
pub const MAX_BOARDS: usize = 16;
/// Orders that can wait for a free bus.
pub const ORDER_QUEUE: usize = 8;

/// Static configuration of the master. Times in µs, on the clock passed to every call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MasterConfig {
    /// The bus line: character time for the wire time of what is sent and for the silences.
    pub line: LineConfig,
    /// A polled or addressed board must start its answer within this time after the end of
    /// the question ([`bus_protocol::timing::ANSWER_WINDOW_US`]). Once it has started, the
    /// exchange also ends when the board stays silent this long after its last byte.
    pub answer_window_us: u32,
    /// The poll cycle ([`bus_protocol::timing::POLL_CYCLE_US`]): every watched board is
    /// polled once per cycle, in turn, then the bus is left silent until the cycle's end.
    pub cycle_us: u32,
    /// Frames a polled board may send in answer (`Poll::budget`,
    /// [`bus_protocol::timing::MAX_POLL_BUDGET`]), clamped to `1..=MAX_POLL_BUDGET`.
    pub budget: u8,
    /// Consecutive missed answers after which a present board is reported absent
    /// ([`bus_protocol::timing::ABSENT_AFTER_TIMEOUTS`]).
    pub absent_after: u8,
    /// How long a discovery poll waits for the answer to start (after the question's end).
    pub discovery_window_us: u32,
    /// Longest discovery, from the first [`Master::poll`]: boards still silent then are left
    /// behind (expected ones reported absent) and the cycles start.
    pub discovery_us: u32,
    /// After discovery, one scanned address that never answered is polled every this many
    /// cycles (a board plugged in or booted late is found); 0: never.
    pub probe_every_cycles: u16,
}

impl MasterConfig {
    /// The protocol's timing (`bus_protocol::timing`) at 1 Mbaud: 1 ms answer window, 10 ms
    /// cycle, budget 8, absent after 3 misses; discovery polls wait 1 ms, discovery lasts at
    /// most 100 ms, one never-seen address probed every 10 cycles.
    pub const DEFAULT: MasterConfig = MasterConfig {
        line: LineConfig::DEFAULT,
        answer_window_us: bus_protocol::timing::ANSWER_WINDOW_US,
        cycle_us: bus_protocol::timing::POLL_CYCLE_US,
        budget: bus_protocol::timing::MAX_POLL_BUDGET,
        absent_after: bus_protocol::timing::ABSENT_AFTER_TIMEOUTS,
        discovery_window_us: bus_protocol::timing::ANSWER_WINDOW_US,
        discovery_us: 100_000,
        probe_every_cycles: 10,
    };

    /// Minimum silence between the end of the last frame on the bus and the master's next
    /// frame, µs (rounded up): the protocol's inter-frame silence at this line's speed.
    pub const fn silence_us(&self) -> u64 {
        self.line.inter_frame_silence_ns().div_ceil(1000)
    }

    /// One character on this line, µs (rounded up).
    pub const fn char_us(&self) -> u64 {
        self.line.char_time_us()
    }

    /// Silence after which a partial frame is discarded, µs (rounded up).
    pub const fn idle_timeout_us(&self) -> u64 {
        self.line.idle_timeout_ns().div_ceil(1000)
    }

    /// Wire time of `bytes` characters sent back to back, µs (rounded up).
    pub const fn wire_us(&self, bytes: usize) -> u64 {
        self.line.chars_time_ns(bytes as u32).div_ceil(1000)
    }
}

impl Default for MasterConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How the master watches an address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Watch {
    /// A board that should be there: polled every cycle whether it answers or not, reported
    /// absent if discovery ends without its answer.
    Expected,
    /// An address where a board may be: discovery looks for it; if it never answered, it is
    /// only probed now and then ([`MasterConfig::probe_every_cycles`]). Once it has answered
    /// it is polled every cycle like an expected board.
    Scan,
}

/// What the master knows of a board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Presence {
    /// It has never answered.
    Unknown,
    /// It answered, and has not missed [`MasterConfig::absent_after`] answers in a row since.
    Present,
    /// Reported absent: missed that many answers in a row (or, expected, never answered
    /// during discovery). Still polled once per cycle; back when it answers.
    Absent,
}

/// Why a question was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Question {
    /// A poll during discovery (window [`MasterConfig::discovery_window_us`]).
    Discovery,
    /// A poll of a cycle.
    Poll,
    /// A poll of a never-seen scanned address, after discovery.
    Probe,
    /// An order from the queue, addressed to one board (answered `Ack`/`Nack` or data).
    Order,
}

/// What happened, for the owner's record or log. Times in µs on the master's clock.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MasterEvent {
    /// A `Poll` went out.
    Polled {
        /// The polled board.
        address: Address,
        /// Discovery, cycle or probe.
        question: Question,
        /// When it was handed to the line.
        at_us: u64,
    },
    /// An order from the queue went out.
    OrderSent {
        /// Its destination, if the bytes are one valid frame.
        to: Option<Address>,
        /// The master waits for an answer (a valid frame to one board).
        awaits_answer: bool,
        /// When it was handed to the line.
        at_us: u64,
    },
    /// The board answered: the exchange is over.
    Answered {
        /// The board.
        address: Address,
        /// What it answered.
        question: Question,
        /// When the question was handed to the line.
        sent_us: u64,
        /// From the end of the question (sent + its wire time) to the start of the answer's
        /// first character (received − one character), on the master's clock.
        latency_us: u32,
        /// Valid frames of the answer (a poll's answer ends with `NothingToSend` or when the
        /// budget is used).
        frames: u8,
    },
    /// A frame of an answer, other than `NothingToSend` (a report, an `Ack`/`Nack`, data).
    Received {
        /// The frame.
        frame: Frame,
        /// When its last byte arrived.
        at_us: u64,
    },
    /// No valid answer: nothing started within the window, or what came was broken.
    Timeout {
        /// The board.
        address: Address,
        /// What was not answered.
        question: Question,
        /// When the question was handed to the line.
        sent_us: u64,
        /// Missed answers in a row, this one included.
        misses: u8,
    },
    /// A board answered for the first time.
    Found {
        /// The board.
        address: Address,
        /// When.
        at_us: u64,
    },
    /// A board is reported absent (it is still polled once per cycle).
    Absent {
        /// The board.
        address: Address,
        /// When.
        at_us: u64,
        /// Missed answers in a row (for an expected board silent through discovery: its
        /// unanswered discovery polls).
        misses: u8,
    },
    /// An absent board answered again.
    Back {
        /// The board.
        address: Address,
        /// When.
        at_us: u64,
    },
    /// Discovery is over: the poll cycles start now.
    DiscoveryDone {
        /// When.
        at_us: u64,
        /// Boards that have answered.
        present: u8,
    },
    /// A broken frame was heard (bad CRC, truncated, ...): discarded.
    BadFrame {
        /// Why.
        error: DecodeError,
        /// When it was detected.
        at_us: u64,
    },
    /// A valid frame nobody asked for: outside an exchange, or from another board than the
    /// one questioned. Discarded (only the master speaks unasked).
    Stray {
        /// Its source.
        src: Address,
        /// Its destination.
        dst: Address,
        /// When its last byte arrived.
        at_us: u64,
    },
}

/// The master's side of the bus: the line it drives and where its events go.
pub trait MasterIo {
    /// Puts `bytes` (whole frames) on the bus now.
    fn send(&mut self, bytes: &[u8]);
    /// Something happened (see [`MasterEvent`]).
    fn event(&mut self, event: MasterEvent);
}

/// Why an order was not queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum OrderError {
    /// [`ORDER_QUEUE`] orders are already waiting.
    QueueFull,
    /// The frame cannot be encoded.
    Encode(EncodeError),
    /// More than [`MAX_FRAME`] bytes.
    TooLong,
}

/// Why an address was not added.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RosterError {
    /// [`MAX_BOARDS`] addresses are already watched.
    Full,
    /// The IA itself or the broadcast address: not a board to poll.
    NotABoard,
}

/// Counters, for logs and the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MasterStats {
    /// Polls sent (discovery, cycles and probes).
    pub polls: u32,
    /// Orders sent.
    pub orders: u32,
    /// Exchanges answered.
    pub answers: u32,
    /// Exchanges without a valid answer.
    pub timeouts: u32,
    /// Broken frames heard.
    pub bad_frames: u32,
    /// Valid frames nobody asked for.
    pub stray_frames: u32,
    /// Poll cycles started.
    pub cycles: u32,
}

/// One watched board, as the owner sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BoardInfo {
    /// Its address.
    pub address: Address,
    /// How it is watched.
    pub watch: Watch,
    /// What the master knows.
    pub presence: Presence,
    /// Missed answers in a row.
    pub misses: u8,
    /// Polls sent to it.
    pub polls: u32,
    /// Answers from it.
    pub answers: u32,
    /// Polls and orders it did not answer.
    pub timeouts: u32,
}

/// An order waiting for the bus.
#[derive(Debug, Clone)]
struct Order {
    bytes: Vec<u8, MAX_FRAME>,
    /// The board whose answer closes the exchange (a valid frame to one board).
    answer_from: Option<Address>,
    /// Destination, if the bytes are one valid frame.
    to: Option<Address>,
}

/// The open exchange: a question is out, the master waits for its answer.
#[derive(Debug, Clone, Copy)]
struct Exchange {
    address: Address,
    question: Question,
    /// Index in `boards`, if the address is watched.
    slot: Option<usize>,
    sent_us: u64,
    /// The answer must start by then (question end + window).
    deadline_us: u64,
    /// The question's end on the wire (sent + wire time).
    q_end_us: u64,
    /// Arrival of the first byte after the question, if any.
    first_rx_us: Option<u64>,
    /// Valid frames from the addressee.
    frames: u8,
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    /// Looking for the boards: `until_us` is set at the first `poll`; `next` is the slot to
    /// try first.
    Discovery { until_us: Option<u64>, next: usize },
    /// Poll cycles: the current one started at `start_us`; `next` is the first slot not yet
    /// considered in it; `probe_done`: its probe slot is used (or not due).
    Cycles {
        start_us: u64,
        next: usize,
        probe_done: bool,
    },
    /// No cycle starts any more ([`Master::stop_cycles_at`]); queued orders are still sent.
    Stopped,
}

/// The bus master. Drive it with [`on_byte`](Master::on_byte) for every received byte and
/// [`poll`](Master::poll) often (at least at [`next_deadline_us`](Master::next_deadline_us)).
#[derive(Debug, Clone)]
pub struct Master {
    config: MasterConfig,
    boards: Vec<BoardInfo, MAX_BOARDS>,
    orders: Deque<Order, ORDER_QUEUE>,
    decoder: Decoder,
    phase: Phase,
    exchange: Option<Exchange>,
    /// The master may start sending at this time (end of the last activity + silence).
    bus_free_us: u64,
    last_rx_us: u64,
    /// The idle check ran since the last byte.
    line_quiet: bool,
    /// No cycle starts at or after this time.
    stop_us: Option<u64>,
    /// The cycle counter for probes.
    cycle_count: u32,
    /// The next never-seen slot to probe.
    probe_next: usize,
    stats: MasterStats,
}

impl Master {
    /// A master with no board to watch yet (add them with [`watch`](Self::watch)).
    pub fn new(config: MasterConfig) -> Self {
        Master {
            config,
            boards: Vec::new(),
            orders: Deque::new(),
            decoder: Decoder::new(),
            phase: Phase::Discovery {
                until_us: None,
                next: 0,
            },
            exchange: None,
            bus_free_us: 0,
            last_rx_us: 0,
            line_quiet: true,
            stop_us: None,
            cycle_count: 0,
            probe_next: 0,
            stats: MasterStats::default(),
        }
    }

    /// A master that scans every board address: the MF boards `1..=15` (their address
    /// switches) and the power board.
    pub fn scanning_all(config: MasterConfig) -> Self {
        let mut m = Master::new(config);
        for raw in Address::MF_FIRST..=Address::MF_LAST {
            if let Ok(a) = Address::multi_function(raw) {
                let _ = m.watch(a, Watch::Scan);
            }
        }
        let _ = m.watch(Address::POWER, Watch::Scan);
        m
    }

    /// Adds `address` to the boards polled, in this order. Watching an address twice keeps
    /// the first entry.
    pub fn watch(&mut self, address: Address, watch: Watch) -> Result<(), RosterError> {
        if address == Address::IA || address.is_broadcast() {
            return Err(RosterError::NotABoard);
        }
        if self.slot_of(address).is_some() {
            return Ok(());
        }
        let info = BoardInfo {
            address,
            watch,
            presence: Presence::Unknown,
            misses: 0,
            polls: 0,
            answers: 0,
            timeouts: 0,
        };
        self.boards.push(info).map_err(|_| RosterError::Full)
    }

    /// The configuration.
    pub fn config(&self) -> &MasterConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> MasterStats {
        self.stats
    }

    /// Every watched board, in polling order.
    pub fn boards(&self) -> impl Iterator<Item = BoardInfo> + '_ {
        self.boards.iter().copied()
    }

    /// What the master knows of `address` (`None`: not watched).
    pub fn presence(&self, address: Address) -> Option<Presence> {
        self.slot_of(address).map(|i| self.boards[i].presence)
    }

    /// `true` while discovery goes on.
    pub fn discovering(&self) -> bool {
        matches!(self.phase, Phase::Discovery { .. })
    }

    /// `true` while a question is out and its answer awaited: the only time a board may
    /// drive the bus.
    pub fn exchange_open(&self) -> bool {
        self.exchange.is_some()
    }

    /// Queues an order, sent as soon as the bus is free between two exchanges (before the
    /// next poll). An order to one board opens an exchange closed by its answer.
    pub fn push_order(&mut self, frame: &Frame) -> Result<(), OrderError> {
        let bytes = frame.to_bytes().map_err(OrderError::Encode)?;
        let answer_from = (!frame.dst.is_broadcast()).then_some(frame.dst);
        self.enqueue(Order {
            bytes,
            answer_from,
            to: Some(frame.dst),
        })
    }

    /// Queues bytes as they are (fault injection: garbage, broken frames). If they are one
    /// valid frame from the IA to one board, its answer is awaited as for
    /// [`push_order`](Self::push_order).
    pub fn push_raw(&mut self, bytes: &[u8]) -> Result<(), OrderError> {
        let bytes = Vec::from_slice(bytes).map_err(|_| OrderError::TooLong)?;
        let mut decoder = Decoder::new();
        let mut frames = 0usize;
        let mut errors = 0usize;
        let mut only = None;
        decoder.feed_all(&bytes, |r| match r {
            Ok(f) => {
                frames += 1;
                only = Some((f.src, f.dst));
            }
            Err(_) => errors += 1,
        });
        let single = if frames == 1 && errors == 0 {
            only
        } else {
            None
        };
        let to = single.map(|(_, dst)| dst);
        let answer_from = single
            .filter(|(src, dst)| *src == Address::IA && !dst.is_broadcast())
            .map(|(_, dst)| dst);
        self.enqueue(Order {
            bytes,
            answer_from,
            to,
        })
    }

    /// Orders waiting for the bus.
    pub fn queued_orders(&self) -> usize {
        self.orders.len()
    }

    /// No poll cycle starts at or after `at_us` (the owner's end of run); the cycle in
    /// progress finishes, queued orders are still sent.
    pub fn stop_cycles_at(&mut self, at_us: u64) {
        self.stop_us = Some(at_us);
    }

    /// `true` when nothing is in progress or due: no exchange open, no order queued, no
    /// discovery or cycle under way, and no cycle will start (see
    /// [`stop_cycles_at`](Self::stop_cycles_at)).
    pub fn is_done(&self, now_us: u64) -> bool {
        if self.exchange.is_some() || !self.orders.is_empty() {
            return false;
        }
        match self.phase {
            Phase::Discovery { .. } => false,
            Phase::Cycles { start_us, .. } => {
                !self.cycle_pending()
                    && self.stop_us.is_some_and(|stop| {
                        next_cycle_start(&self.config, start_us, now_us) >= stop
                    })
            }
            Phase::Stopped => true,
        }
    }

    fn enqueue(&mut self, order: Order) -> Result<(), OrderError> {
        self.orders
            .push_back(order)
            .map_err(|_| OrderError::QueueFull)
    }

    fn slot_of(&self, address: Address) -> Option<usize> {
        self.boards.iter().position(|b| b.address == address)
    }
}
