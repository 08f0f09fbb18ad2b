//! The echo of a half-duplex adapter: on one wire (an RS485 pair, the AX-12's TTL line) the
//! adapter hears what it sends. What the rig wrote comes back, and must not be taken for the
//! other side's bytes.

use std::collections::VecDeque;

/// Drops, from what is read, the bytes just written.
#[derive(Debug, Default, Clone)]
pub struct EchoFilter {
    on: bool,
    expected: VecDeque<u8>,
    /// Echoed bytes dropped.
    pub dropped: u64,
    /// Bytes that should have been the echo but were not (someone else drove the line).
    pub mismatches: u64,
}

impl EchoFilter {
    /// A filter; `on = false` passes everything.
    pub fn new(on: bool) -> Self {
        EchoFilter {
            on,
            ..EchoFilter::default()
        }
    }

    /// `bytes` were written to the line.
    pub fn sent(&mut self, bytes: &[u8]) {
        if self.on {
            self.expected.extend(bytes.iter().copied());
        }
    }

    /// What of `bytes`, just read, is not our echo.
    pub fn filter(&mut self, bytes: &[u8]) -> Vec<u8> {
        let mut fresh = Vec::with_capacity(bytes.len());
        for &b in bytes {
            match self.expected.pop_front() {
                Some(e) if e == b => self.dropped += 1,
                Some(_) => {
                    // Not our echo: the line was driven by someone else; stop expecting it.
                    self.mismatches += 1;
                    self.expected.clear();
                    fresh.push(b);
                }
                None => fresh.push(b),
            }
        }
        fresh
    }
}
