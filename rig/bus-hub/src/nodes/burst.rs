//! What a node behind a byte stream (a QEMU socket, a serial adapter) does with the characters
//! it receives: it passes them on a burst at a time, so that the peer reads one frame at once
//! (QEMU then raises one RX interrupt per frame rather than one per byte).

use std::collections::VecDeque;

use crate::node::RxChar;

/// The most characters held back waiting for the end of a burst (a frame is at most 128).
pub const BURST_MAX: usize = 256;

/// Received characters waiting to be written to the peer.
#[derive(Debug, Default)]
pub struct BurstQueue {
    /// The characters, oldest first; the writer drains what it wrote.
    pub out: VecDeque<u8>,
    holding: bool,
}

impl BurstQueue {
    /// Queues `rx`; returns whether to write the queue now (its burst ended, or it is long).
    pub fn push(&mut self, rx: RxChar) -> bool {
        self.out.push_back(rx.byte);
        self.holding = rx.more_follows && self.out.len() < BURST_MAX;
        !self.holding
    }

    /// The queue ends inside a burst: hold it until the burst ends.
    pub fn holding(&self) -> bool {
        self.holding
    }
}
