//! One UART of a QEMU board as a node of a line (the bus, its AX-12 bus or its I/O link): the
//! bytes the plugin stamped go on the wire at their instruction times, and the bytes due to the
//! board wait here until the coordinator injects them while the vCPU is parked.
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use bus_hub::{BusNode, NodeError, RxChar};

/// What the coordinator and the node share.
#[derive(Debug, Default)]
pub struct LineQueue {
    /// Stamped bytes not yet on the wire: (guest time ns, byte), in time order.
    pub tx: VecDeque<(u64, u8)>,
    /// Bytes delivered to the board, to inject: (byte, wire end ns).
    pub rx: Vec<(u8, u64)>,
    /// Set when the board is gone (QEMU died or was declared stuck): the node leaves the line.
    pub gone: Option<String>,
}

/// Shared handle on a [`LineQueue`].
pub type Queue = Arc<Mutex<LineQueue>>;

pub(crate) fn lock(q: &Queue) -> std::sync::MutexGuard<'_, LineQueue> {
    q.lock().unwrap_or_else(|e| e.into_inner())
}

/// The node on the hub.
pub struct QemuLine {
    name: String,
    queue: Queue,
}

impl QemuLine {
    /// A node named `name` around `queue`.
    pub fn new(name: impl Into<String>, queue: Queue) -> Self {
        QemuLine {
            name: name.into(),
            queue,
        }
    }
}

impl BusNode for QemuLine {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll_tx(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError> {
        let mut q = lock(&self.queue);
        while let Some(&(t, b)) = q.tx.front() {
            if t > now_ns {
                break;
            }
            out.push(b);
            q.tx.pop_front();
        }
        if let Some(reason) = q.gone.clone() {
            return Err(NodeError::Disconnected {
                node: self.name.clone(),
                reason,
            });
        }
        Ok(())
    }

    fn deliver(&mut self, rx: RxChar, _now_ns: u64) -> Result<(), NodeError> {
        lock(&self.queue).rx.push((rx.byte, rx.end_ns));
        Ok(())
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        let q = lock(&self.queue);
        if q.gone.is_some() {
            return Some(0);
        }
        q.tx.front().map(|&(t, _)| t)
    }
}
