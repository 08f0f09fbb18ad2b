//! What travels on the wire: character timing, wire events and their sinks.

use std::fmt;

/// Index of a node in a [`Hub`](crate::Hub), in the order nodes were added (0, 1, 2, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u16);

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// UART parity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Parity {
    /// No parity bit.
    #[default]
    None,
    /// Even parity bit.
    Even,
    /// Odd parity bit.
    Odd,
}

/// UART character format. Only its length in bits matters to the hub.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameFormat {
    /// Data bits (5..=9).
    pub data_bits: u8,
    /// Parity.
    pub parity: Parity,
    /// Stop bits (1 or 2).
    pub stop_bits: u8,
}

impl FrameFormat {
    /// 8 data bits, no parity, 1 stop bit: 10 bits per character.
    pub const N81: FrameFormat = FrameFormat {
        data_bits: 8,
        parity: Parity::None,
        stop_bits: 1,
    };

    /// Bits per character on the wire, start bit included.
    pub fn bits_per_char(&self) -> u32 {
        let parity = if self.parity == Parity::None { 0 } else { 1 };
        1 + u32::from(self.data_bits) + parity + u32::from(self.stop_bits)
    }
}

impl Default for FrameFormat {
    fn default() -> Self {
        Self::N81
    }
}

/// Flags of a [`WireEvent`] (a bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct WireFlags(pub u8);

impl WireFlags {
    /// No flag.
    pub const NONE: WireFlags = WireFlags(0);
    /// The character overlapped in wire time with a character driven by another node.
    pub const COLLIDED: WireFlags = WireFlags(1 << 0);
    /// The driving node was disconnected before the character's wire time ended (it is still
    /// delivered: the UART had already shifted it out).
    pub const SENDER_GONE: WireFlags = WireFlags(1 << 1);

    /// Whether every flag of `other` is set.
    pub fn contains(self, other: WireFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: WireFlags) {
        self.0 |= other.0;
    }

    /// Whether the character collided.
    pub fn collided(self) -> bool {
        self.contains(Self::COLLIDED)
    }
}

/// One character driven on the wire, as reported to a [`WireSink`] once its wire time has ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireEvent {
    /// The node that drove it.
    pub node: NodeId,
    /// The byte the node drove.
    pub byte: u8,
    /// What the receivers got: equal to `byte` unless collided (see the crate's corruption model).
    pub line: u8,
    /// Wire start (start bit), ns of run time.
    pub start_ns: u64,
    /// Wire end (end of the stop bits), ns of run time. Receivers get the character at this time.
    pub end_ns: u64,
    /// Flags.
    pub flags: WireFlags,
}

impl WireEvent {
    /// Start time in whole µs (truncated).
    pub fn start_us(&self) -> u64 {
        self.start_ns / 1_000
    }

    /// End time in whole µs (truncated).
    pub fn end_us(&self) -> u64 {
        self.end_ns / 1_000
    }
}

/// Why a node left the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NodeEventKind {
    /// The node's peer closed its end (e.g. QEMU exited).
    Disconnected {
        /// Human-readable cause.
        reason: String,
    },
}

/// Something that happened to a node (not a character).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEvent {
    /// The node.
    pub node: NodeId,
    /// When the hub noticed, ns of run time.
    pub at_ns: u64,
    /// What happened.
    pub kind: NodeEventKind,
}

/// Receives every wire character (in wire end-time order) and node event.
///
/// Implementations: [`RecordingSink`], [`NullSink`], the trace recorder, the iceoryx2 publisher
/// (`fabric::WirePublisherSink`). Combine several with a tuple `(a, b)` or a `Vec<Box<dyn WireSink>>`.
pub trait WireSink {
    /// One character whose wire time ended.
    fn on_wire(&mut self, ev: &WireEvent);
    /// A node event (default: ignored).
    fn on_node_event(&mut self, _ev: &NodeEvent) {}
}

/// A sink that drops everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NullSink;

impl WireSink for NullSink {
    fn on_wire(&mut self, _ev: &WireEvent) {}
}

/// A sink that keeps everything in memory.
#[derive(Debug, Default, Clone)]
pub struct RecordingSink {
    /// Wire characters, in report order.
    pub wire: Vec<WireEvent>,
    /// Node events, in report order.
    pub node_events: Vec<NodeEvent>,
}

impl WireSink for RecordingSink {
    fn on_wire(&mut self, ev: &WireEvent) {
        self.wire.push(*ev);
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        self.node_events.push(ev.clone());
    }
}

impl<S: WireSink + ?Sized> WireSink for &mut S {
    fn on_wire(&mut self, ev: &WireEvent) {
        (**self).on_wire(ev)
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        (**self).on_node_event(ev)
    }
}

impl<S: WireSink + ?Sized> WireSink for Box<S> {
    fn on_wire(&mut self, ev: &WireEvent) {
        (**self).on_wire(ev)
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        (**self).on_node_event(ev)
    }
}

impl<A: WireSink, B: WireSink> WireSink for (A, B) {
    fn on_wire(&mut self, ev: &WireEvent) {
        self.0.on_wire(ev);
        self.1.on_wire(ev);
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        self.0.on_node_event(ev);
        self.1.on_node_event(ev);
    }
}

impl<S: WireSink> WireSink for Vec<S> {
    fn on_wire(&mut self, ev: &WireEvent) {
        for s in self.iter_mut() {
            s.on_wire(ev);
        }
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        for s in self.iter_mut() {
            s.on_node_event(ev);
        }
    }
}
