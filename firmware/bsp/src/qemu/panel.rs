//! The IA board's panel, beacon and LEDs under QEMU, over the I/O link: `Panel` and `Beacon`
//! from the rig (drained from UART2's receive FIFO by the link's interrupt, `INPUTS`, into a
//! queue the idle loop decodes: a strategy tick keeps the idle loop busy longer than the
//! 16-byte FIFO lasts at 1 Mbaud), `Leds` to it.
use heapless::spsc::{Consumer, Producer, Queue};
use io_link::{FromBoard, ToBoard};

use super::Uart;
use crate::panel::PanelInput;

/// Link bytes the interrupt can queue before the idle loop takes them: several beacons.
const LINK_QUEUE: usize = 256;

static mut LINK_BYTES: Queue<u8, LINK_QUEUE> = Queue::new();

/// The link's receive interrupt side: call [`drain`](Self::drain) from `INPUTS`.
pub struct PanelLinkRx {
    link: Uart,
    queue: Producer<'static, u8, LINK_QUEUE>,
}

impl PanelLinkRx {
    /// Moves every received byte into the queue (a full queue drops the byte: the decoder
    /// resynchronises at the next frame and logs a malformed one).
    pub fn drain(&mut self) {
        // Cleared first: a byte arriving after the last read raises it again.
        self.link.clear_rx_interrupt();
        while let Some(b) = self.link.read() {
            let _ = self.queue.enqueue(b);
        }
    }
}

/// The panel and the beacon as the rig sends them.
pub struct PanelLink {
    bytes: Consumer<'static, u8, LINK_QUEUE>,
    decoder: io_link::Decoder<ToBoard>,
}

impl crate::PanelInputs for PanelLink {
    fn pending(&self) -> bool {
        self.bytes.ready()
    }

    fn next(&mut self) -> Option<PanelInput> {
        while let Some(byte) = self.bytes.dequeue() {
            match self.decoder.push(byte) {
                Some(Ok(ToBoard::Panel(p))) => return Some(PanelInput::Panel(p)),
                Some(Ok(ToBoard::Beacon { count, positions })) => {
                    return Some(PanelInput::Beacon { count, positions })
                }
                Some(Ok(_)) => {}
                Some(Err(e)) => defmt::warn!("I/O link: {}", e),
                None => {}
            }
        }
        None
    }
}

/// The LEDs, sent to the rig when they change.
pub struct LedsLink {
    link: Uart,
    last: Option<u8>,
}

impl crate::Leds for LedsLink {
    fn set(&mut self, bits: u8) {
        if self.last == Some(bits) {
            return;
        }
        self.last = Some(bits);
        let mut buf = [0u8; io_link::MAX_FRAME];
        if let Ok(frame) = io_link::encode(&FromBoard::Leds { bits }, &mut buf) {
            for &b in frame {
                self.link.write_byte(b);
            }
        }
    }
}

impl super::Board {
    /// The IA board's panel and beacon (the link's receive side: its interrupt, `INPUTS`,
    /// which this enables, and the idle loop's decoder) and its LEDs (the transmit side),
    /// after `read_straps`; and the bus and aux UARTs. Call it once.
    pub fn ia_io(self) -> (Uart, Uart, PanelLinkRx, PanelLink, LedsLink) {
        // SAFETY: after `read_straps` the link's receiver is only read by the interrupt side
        // and its transmitter only written by the LEDs.
        let mut rx = unsafe { self.link.alias() };
        rx.listen_rx();
        // SAFETY: `ia_io` consumes the board, so the queue is split once.
        let (producer, consumer) = unsafe { (*core::ptr::addr_of_mut!(LINK_BYTES)).split() };
        (
            self.bus,
            self.aux,
            PanelLinkRx {
                link: rx,
                queue: producer,
            },
            PanelLink {
                bytes: consumer,
                decoder: io_link::Decoder::new(),
            },
            LedsLink {
                link: self.link,
                last: None,
            },
        )
    }
}
