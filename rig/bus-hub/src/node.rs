//! The node trait: anything that can drive and receive characters on the bus.

use std::os::unix::io::RawFd;

use crate::wire::WireFlags;

/// Why a node call failed. The hub treats every error as "this node left the bus": it reports a
/// [`NodeEvent`](crate::NodeEvent), stops polling the node and goes on with the others.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The peer closed its end of the connection.
    #[error("node `{node}` disconnected: {reason}")]
    Disconnected {
        /// Node name.
        node: String,
        /// Cause (EOF, broken pipe, ...).
        reason: String,
    },
    /// Any other I/O failure on the node's transport.
    #[error("I/O error on node `{node}` while {action}: {source}")]
    Io {
        /// Node name.
        node: String,
        /// What the node was doing ("reading", "writing").
        action: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// A character handed to a receiving node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxChar {
    /// The byte as seen on the line (corrupted if collided).
    pub byte: u8,
    /// Wire start of the character, ns of run time.
    pub start_ns: u64,
    /// Wire end of the character, ns of run time (the hub delivers at or after this time).
    pub end_ns: u64,
    /// Flags of the wire character. A real UART would at most see a framing error; emulated
    /// receivers may use [`WireFlags::COLLIDED`] to model one.
    pub flags: WireFlags,
    /// The sender has more characters on the wire right after this one (the same burst). A
    /// node that forwards to a process may hold characters until the burst ends and pass
    /// them in one write: the receiver sees each character no earlier than its wire end, and
    /// wakes once per burst rather than once per character.
    pub more_follows: bool,
}

/// One participant of the bus. Object safe: the hub holds `Box<dyn BusNode>`.
///
/// The hub calls the node from its own (single) thread:
/// - [`poll_tx`](BusNode::poll_tx) on every step, to collect bytes the node drives now;
/// - [`deliver`](BusNode::deliver) for every character another node drove (and its own ones if
///   local echo is on), no earlier than the character's wire end time;
/// - [`raw_fd`](BusNode::raw_fd) once when the node is added: a readable fd the hub waits on
///   (epoll) so that it wakes when the node has bytes to send;
/// - [`next_wakeup_ns`](BusNode::next_wakeup_ns) after every step, for nodes that transmit at
///   times of their own (scripted or emulated nodes with no fd).
pub trait BusNode: Send {
    /// A name for traces and errors (e.g. `"ia"`, `"mf1"`, `"power"`).
    fn name(&self) -> &str;

    /// Appends to `out` the bytes the node drives at run time `now_ns` (the hub timestamps them
    /// `now_ns` and serialises them at the baud rate). Must not block.
    fn poll_tx(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError>;

    /// Hands the node a character received from the bus at run time `now_ns` (>= `rx.end_ns`).
    /// Must not block.
    fn deliver(&mut self, rx: RxChar, now_ns: u64) -> Result<(), NodeError>;

    /// A file descriptor that becomes readable when [`poll_tx`](BusNode::poll_tx) would return
    /// bytes. `None` for in-process nodes.
    fn raw_fd(&self) -> Option<RawFd> {
        None
    }

    /// The next run time at which the node wants `poll_tx` called even if its fd is not readable
    /// (e.g. a scripted transmission, a reply delay). `None` if it has nothing timed pending.
    fn next_wakeup_ns(&self) -> Option<u64> {
        None
    }

    /// On the host clock: the run's clock, handed over as the run starts (its zero is the
    /// run's start, whenever the node was made), for nodes that stamp what they read when they
    /// read it. Others ignore it.
    fn start_clock(&mut self, _clock: crate::MonotonicClock) {}
}

/// Per-node options given to [`Hub::add_node_with`](crate::Hub::add_node_with).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NodeOptions {
    /// The node also receives the characters it drives (as an RS485 transceiver with its
    /// receiver enabled while transmitting, RE tied low, would). Default off.
    pub local_echo: bool,
}
