//! # bus-hub: the RS485 multi-drop half-duplex medium of the HIL rig
//!
//! Boards (firmware in QEMU behind a Unix socket, emulated boards in process, later real boards
//! behind a serial adapter) are [`BusNode`]s added to one [`Hub`]. The hub deals in bytes only;
//! it knows nothing of the bus protocol.
//!
//! ## Model
//! - **Broadcast.** Every character a node drives reaches every *other* connected node. A node
//!   added with [`NodeOptions::local_echo`] also receives its own characters.
//! - **Wire time.** A character lasts `bits_per_char / baud` (8N1 = 10 bits: 10 µs at 1 Mbaud,
//!   86.806 µs at 115 200). A node's bytes are serialised: byte k of a burst starts when the
//!   previous one ended, or when it arrived if the node's wire was idle. Back-to-back character
//!   times are computed from the start of the burst so they do not drift.
//! - **Delivery at wire end.** Receivers get a character no earlier than its wire end time, so
//!   a QEMU firmware that gets a question in one burst cannot answer while the question is still
//!   on the wire.
//! - **Collisions.** Two characters of different nodes whose wire intervals overlap
//!   (`a.start < b.end && b.start < a.end`) collide. *Corruption model (deterministic):* the
//!   receivers get the bitwise AND of the character with every character it overlapped — as if
//!   the dominant (0) level won on the line — and both are flagged [`WireFlags::COLLIDED`].
//!   Each character is still delivered once (receivers see two corrupted characters, in wire end
//!   order). Each overlapping pair counts one in [`HubStats::collisions`]; each collided
//!   character counts in its sender's [`NodeStats::collided_chars`].
//! - **Departure.** A node whose call fails (EOF, broken pipe, I/O error) leaves the bus: a
//!   [`NodeEvent`] goes to the sink, the node is no longer polled or delivered to, the run goes
//!   on. Characters it had already put on the wire are still delivered
//!   ([`WireFlags::SENDER_GONE`]).
//! - **Reporting.** Every character is reported to the [`WireSink`] once its wire time ended
//!   (when its collided flag is final), in (end, start, node) order, as a [`WireEvent`] carrying
//!   the driven byte and the byte on the line.
//!
//! ## Time base
//! All times are `u64` nanoseconds of run time (since the hub's clock zero), behind the
//! [`Clock`] trait: [`MonotonicClock`] (real time, `CLOCK_MONOTONIC`) or [`ManualClock`]
//! (virtual time: the scenario runner's one clock, stepped event by event in lockstep with the
//! QEMU boards, and tests). ns rather than µs so 115 200-baud character
//! times do not accumulate rounding; [`WireEvent::start_us`] converts.
//!
//! ## Driving the hub
//! - [`Hub::step`]: one deterministic step at the clock's current time (tests set a
//!   [`ManualClock`] and step).
//! - [`Hub::run_until`]: the loop, until a stop flag, a run-time limit, or all nodes are gone.
//!   On a virtual clock it jumps from deadline to deadline (deterministic, faster than real
//!   time; meant for in-process nodes).
//!
//! ## Wait strategy (real time)
//! One hub thread. It sleeps in `epoll_wait` on the node fds and a `timerfd` armed for
//! the next deadline minus [`HubConfig::spin_ns`] (default 20 µs), with the thread's timer slack
//! set to 1 ns (`prctl(PR_SET_TIMERSLACK)`); it then spins for the last few µs calling
//! `epoll_wait` with a zero timeout (so arrivals are still timestamped promptly) until the
//! deadline. Idle, it sleeps up to [`HubConfig::idle_wait_ns`] (5 ms) between looks at its stop
//! flag. Between bus exchanges it therefore uses no CPU; during a burst at 1 Mbaud (one
//! deadline every 10 µs, below the spin window) it spins, which is the price of µs precision.
//! A byte's arrival timestamp is when the hub read it, so a busy host adds latency there, never
//! reorders a node's bytes.
//!
//! ## Example
//! ```
//! use bus_hub::{FakeNode, Hub, HubConfig, ManualClock, RecordingSink};
//! let clock = ManualClock::new();
//! let mut hub = Hub::with_clock(HubConfig::new(1_000_000), Box::new(clock.clone())).unwrap();
//! let a = FakeNode::new("a").send_at(0, &[0x55]);
//! let b = FakeNode::new("b");
//! let b_probe = b.handle();
//! hub.add_node(Box::new(a));
//! hub.add_node(Box::new(b));
//! let mut sink = RecordingSink::default();
//! hub.step(&mut sink);            // t = 0: the byte goes on the wire
//! clock.set_ns(10_000);           // 10 µs later its wire time ends
//! hub.step(&mut sink);
//! assert_eq!(b_probe.received_bytes(), vec![0x55]);
//! assert_eq!(sink.wire[0].end_ns, 10_000);
//! ```

#![warn(missing_docs)]

mod clock;
mod hub;
mod node;
pub mod nodes;
mod wait;
mod wire;

pub use clock::{Clock, ManualClock, MonotonicClock};
pub use hub::{Hub, HubConfig, HubError, HubStats, NodeStats, RunEnd, StepReport};
pub use node::{BusNode, NodeError, NodeOptions, RxChar};
pub use nodes::burst::BurstQueue;
pub use nodes::fake::{FakeHandle, FakeNode, Received};
pub use nodes::responder::{Responder, ResponderNode};
pub use nodes::unix::{accept_within, listen, SocketSetupError, UnixSocketNode};
pub use wait::Waiter;
pub use wire::{
    FrameFormat, NodeEvent, NodeEventKind, NodeId, NullSink, Parity, RecordingSink, WireEvent,
    WireFlags, WireSink,
};
