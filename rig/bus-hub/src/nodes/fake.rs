//! A scripted node for tests.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::node::{BusNode, NodeError, RxChar};

/// A character a [`FakeNode`] received, with the run time it was handed over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// The character.
    pub rx: RxChar,
    /// When the hub delivered it (ns of run time, >= `rx.end_ns`).
    pub at_ns: u64,
}

#[derive(Debug, Default)]
struct FakeState {
    /// (time, bytes) to drive, sorted by time.
    script: VecDeque<(u64, Vec<u8>)>,
    received: Vec<Received>,
    /// When set, the next call to the node fails with `Disconnected`.
    disconnect: bool,
}

/// A node driven by a script of `(time, bytes)` entries that records what it receives.
///
/// The node is boxed into the hub; keep a [`FakeHandle`] (from [`FakeNode::handle`]) to script more
/// bytes, read what it received or simulate a disconnect.
#[derive(Debug)]
pub struct FakeNode {
    name: String,
    state: Arc<Mutex<FakeState>>,
}

/// A handle on a [`FakeNode`]'s state, usable after the node was added to a hub.
#[derive(Debug, Clone)]
pub struct FakeHandle {
    state: Arc<Mutex<FakeState>>,
}

fn lock(state: &Mutex<FakeState>) -> MutexGuard<'_, FakeState> {
    // A poisoned lock only means a test panicked while holding it; the data is still usable.
    state.lock().unwrap_or_else(|e| e.into_inner())
}

impl FakeNode {
    /// A node with an empty script.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            state: Arc::default(),
        }
    }

    /// Adds `bytes` to drive at run time `t_ns` (builder style).
    pub fn send_at(self, t_ns: u64, bytes: &[u8]) -> Self {
        self.handle().send_at(t_ns, bytes);
        self
    }

    /// A handle on this node's state.
    pub fn handle(&self) -> FakeHandle {
        FakeHandle {
            state: Arc::clone(&self.state),
        }
    }
}

impl FakeHandle {
    /// Adds `bytes` to drive at run time `t_ns`.
    pub fn send_at(&self, t_ns: u64, bytes: &[u8]) {
        let mut st = lock(&self.state);
        let pos = st.script.partition_point(|(t, _)| *t <= t_ns);
        st.script.insert(pos, (t_ns, bytes.to_vec()));
    }

    /// Everything received so far.
    pub fn received(&self) -> Vec<Received> {
        lock(&self.state).received.clone()
    }

    /// The received bytes only.
    pub fn received_bytes(&self) -> Vec<u8> {
        lock(&self.state)
            .received
            .iter()
            .map(|r| r.rx.byte)
            .collect()
    }

    /// Makes the node's next call fail with [`NodeError::Disconnected`].
    pub fn disconnect(&self) {
        lock(&self.state).disconnect = true;
    }
}

impl FakeNode {
    fn check(&self, st: &FakeState) -> Result<(), NodeError> {
        if st.disconnect {
            Err(NodeError::Disconnected {
                node: self.name.clone(),
                reason: "fake disconnect".into(),
            })
        } else {
            Ok(())
        }
    }
}

impl BusNode for FakeNode {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll_tx(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError> {
        let mut st = lock(&self.state);
        self.check(&st)?;
        while st.script.front().is_some_and(|(t, _)| *t <= now_ns) {
            if let Some((_, bytes)) = st.script.pop_front() {
                out.extend_from_slice(&bytes);
            }
        }
        Ok(())
    }

    fn deliver(&mut self, rx: RxChar, now_ns: u64) -> Result<(), NodeError> {
        let mut st = lock(&self.state);
        self.check(&st)?;
        st.received.push(Received { rx, at_ns: now_ns });
        Ok(())
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        lock(&self.state).script.front().map(|(t, _)| *t)
    }
}
