//! `frames.jsonl`: every frame decoded from the wire (or decode error), in wire order.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One decoded frame, or a decode error.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Frame {
    /// The line it was decoded on (`bus`).
    pub wire: String,
    /// Node that drove it.
    pub node: String,
    /// Wire start of its first byte, ns of run time.
    pub start_ns: u64,
    /// Wire end of its last byte, ns of run time.
    pub end_ns: u64,
    /// Source address (decoded frames).
    pub src: Option<u8>,
    /// Destination address (decoded frames).
    pub dst: Option<u8>,
    /// The message as the protocol crate displays it, or the decode error.
    pub text: String,
    /// A decode error (garbage, bad CRC, truncated, ...).
    pub error: bool,
    /// The bytes the receivers saw, from its first to its last: what a reader decodes with the
    /// protocol crate (`bus_protocol::Frame::decode`) to get the message as data; `text` is
    /// only for people.
    #[serde(default)]
    pub bytes: Vec<u8>,
    /// For an answer: its latency on the wire, ns from the end of the question's last stop bit
    /// to its own first start bit (paired once, by [`crate::exchange`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_ns: Option<u64>,
}

impl Frame {
    /// A frame decoded on the bus from `src` to `dst` over `[start_ns, end_ns]`, with no text,
    /// no bytes and no latency yet (tests and tools fill in what they need).
    pub fn on_bus(node: &str, src: u8, dst: u8, start_ns: u64, end_ns: u64) -> Frame {
        Frame {
            wire: crate::wire::BUS.into(),
            node: node.into(),
            start_ns,
            end_ns,
            src: Some(src),
            dst: Some(dst),
            text: String::new(),
            error: false,
            bytes: Vec::new(),
            latency_ns: None,
        }
    }

    /// A decoded frame (not an error).
    pub fn is_frame(&self) -> bool {
        !self.error
    }
}
