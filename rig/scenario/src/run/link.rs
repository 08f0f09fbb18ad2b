//! The rig's end of a QEMU board's I/O link (`specs/io-link.md`): it answers the board's
//! `Hello` with its straps and passes PWM outputs to the plant, in virtual time.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use io_link::{FromBoard, Straps, ToBoard};

use crate::plant::Plant;

/// The rig's side of one board's link.
pub struct LinkPeer {
    address: u8,
    straps: Straps,
    decoder: io_link::Decoder<FromBoard>,
    out: Vec<u8>,
    plant: Arc<Mutex<Plant>>,
    /// Set once the board has said `Hello` (and the straps are on their way): the rig's end
    /// of the link has nothing more to say.
    pub hello: Arc<AtomicBool>,
}

impl LinkPeer {
    /// The link of the board at `address` with `straps`, feeding `plant`.
    pub fn new(address: u8, straps: Straps, plant: Arc<Mutex<Plant>>) -> Self {
        LinkPeer {
            address,
            straps,
            decoder: io_link::Decoder::new(),
            out: Vec::new(),
            plant,
            hello: Arc::default(),
        }
    }
}

impl Responder for LinkPeer {
    fn on_byte(&mut self, rx: RxChar, now_ns: u64) {
        match self.decoder.push(rx.byte) {
            Some(Ok(FromBoard::Hello { kind })) => {
                tracing::debug!(?kind, straps = ?self.straps, "board said hello: sending straps");
                self.hello.store(true, Ordering::Relaxed);
                let mut buf = [0u8; io_link::MAX_FRAME];
                let frame = io_link::encode(&ToBoard::Straps(self.straps), &mut buf)
                    .expect("a Straps message fits MAX_FRAME");
                self.out.extend_from_slice(frame);
            }
            Some(Ok(FromBoard::Pwm { pulses })) => {
                let mut plant = self.plant.lock().unwrap_or_else(|e| e.into_inner());
                plant.on_pwm(self.address, &pulses, now_ns / 1000);
            }
            Some(Err(e)) => tracing::warn!("I/O link of board {}: {e}", self.address),
            None => {}
        }
    }

    fn poll(&mut self, _now_ns: u64, out: &mut Vec<u8>) {
        out.append(&mut self.out);
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        (!self.out.is_empty()).then_some(0)
    }
}
