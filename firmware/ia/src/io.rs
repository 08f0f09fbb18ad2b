//! The IA's bus behind board-logic's `MasterIo`: the bus UART's transmit half (the idle loop
//! sends), a queue the RX interrupt fills with timestamped bytes, and the defmt log of the
//! master's events.
use board_logic::master::{MasterEvent, MasterIo, Question};
use heapless::spsc::{Consumer, Producer};

/// Bytes the RX interrupt can queue before the idle loop takes them: a whole answer (at most
/// 128 bytes; the idle loop drains the queue continuously).
pub const RX_QUEUE: usize = 128;

/// The RX interrupt's side: drains the UART into the queue with each byte's arrival time.
pub struct BusRx {
    pub uart: bsp::UartRx,
    pub queue: Producer<'static, (u8, u64), RX_QUEUE>,
}

impl BusRx {
    pub fn drain(&mut self) {
        // Cleared first: a byte arriving after the last read raises it again.
        self.uart.clear_rx_interrupt();
        while let Some(b) = self.uart.read() {
            // A full queue drops the byte: the master sees a broken frame and a timeout.
            let _ = self.queue.enqueue((b, bsp::time::now_us()));
        }
    }
}

/// The idle loop's side of the bus.
pub struct BusIo {
    tx: bsp::UartTx,
    rx: Consumer<'static, (u8, u64), RX_QUEUE>,
}

impl BusIo {
    pub fn new(tx: bsp::UartTx, rx: Consumer<'static, (u8, u64), RX_QUEUE>) -> Self {
        BusIo { tx, rx }
    }

    /// The next received byte and its arrival time (µs).
    pub fn next_byte(&mut self) -> Option<(u8, u64)> {
        self.rx.dequeue()
    }
}

impl MasterIo for BusIo {
    fn send(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.tx.write_byte(b);
        }
    }

    fn event(&mut self, event: MasterEvent) {
        match event {
            MasterEvent::Answered {
                address,
                question,
                latency_us,
                frames,
                ..
            } => defmt::info!(
                "answer address={=u8} latency_us={=u32} frames={=u8} to={}",
                address.raw(),
                latency_us,
                frames,
                question
            ),
            // Discovery and probes of empty addresses are expected to go unanswered.
            MasterEvent::Timeout {
                address,
                question: Question::Poll | Question::Order,
                misses,
                ..
            } => defmt::warn!("timeout address={=u8} misses={=u8}", address.raw(), misses),
            MasterEvent::Found { address, .. } => {
                defmt::info!("board found address={=u8}", address.raw())
            }
            MasterEvent::Absent {
                address, misses, ..
            } => defmt::warn!(
                "board absent address={=u8} misses={=u8}",
                address.raw(),
                misses
            ),
            MasterEvent::Back { address, .. } => {
                defmt::info!("board back address={=u8}", address.raw())
            }
            MasterEvent::DiscoveryDone { present, .. } => {
                defmt::info!("discovery done present={=u8}", present)
            }
            MasterEvent::Received { frame, .. } => defmt::info!("received {}", frame),
            MasterEvent::BadFrame { error, .. } => defmt::warn!("bad frame: {}", error),
            MasterEvent::Stray { src, dst, .. } => {
                defmt::warn!("stray frame {=u8}->{=u8}", src.raw(), dst.raw())
            }
            MasterEvent::Polled { .. }
            | MasterEvent::OrderSent { .. }
            | MasterEvent::Timeout { .. } => {}
        }
    }
}
