//! `trace.jsonl`: every wire character, one JSON object a line, in wire-end order.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The wire every byte is on unless it says otherwise: the RS485 bus.
pub const BUS: &str = "bus";

/// One wire character.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct WireByte {
    /// The line: `bus`, `ax12:<board>` (a board's AX-12 bus), `link:<board>` (its I/O link).
    pub wire: String,
    /// Node that drove it.
    pub node: String,
    /// Byte driven.
    pub byte: u8,
    /// Byte the receivers saw (differs from `byte` when it collided).
    pub line: u8,
    /// Wire start (the start bit's leading edge), ns of run time on the run's clock.
    pub start_ns: u64,
    /// Wire end (the stop bit's end), ns of run time.
    pub end_ns: u64,
    /// It collided with another driver's character.
    pub collided: bool,
}
