//! Adapter for in-process emulated boards.

use crate::node::{BusNode, NodeError, RxChar};

/// Rust code that behaves like a board's bus UART: it reacts to received bytes and to time.
///
/// Wrap it in a [`ResponderNode`] to put it on the bus. All times are ns of run time.
pub trait Responder: Send {
    /// A byte was received (`rx.end_ns` is its wire end time, `now_ns` the delivery time).
    fn on_byte(&mut self, rx: RxChar, now_ns: u64);

    /// Appends the bytes to drive at `now_ns` to `out`.
    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>);

    /// The next time `poll` should be called even if no byte arrives (e.g. the end of a
    /// modelled processing delay before an answer). Default: none.
    fn next_wakeup_ns(&self) -> Option<u64> {
        None
    }
}

/// A [`BusNode`] around a [`Responder`].
pub struct ResponderNode<R> {
    name: String,
    responder: R,
}

impl<R: Responder> ResponderNode<R> {
    /// Wraps `responder` under `name`.
    pub fn new(name: impl Into<String>, responder: R) -> Self {
        Self {
            name: name.into(),
            responder,
        }
    }

    /// The wrapped responder.
    pub fn responder(&self) -> &R {
        &self.responder
    }
}

impl<R: Responder> BusNode for ResponderNode<R> {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll_tx(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError> {
        self.responder.poll(now_ns, out);
        Ok(())
    }

    fn deliver(&mut self, rx: RxChar, now_ns: u64) -> Result<(), NodeError> {
        self.responder.on_byte(rx, now_ns);
        Ok(())
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        self.responder.next_wakeup_ns()
    }
}
