//! The MF board's outputs behind board-logic's traits: the AX-12 half-duplex bus on the aux
//! UART, and the six PWM outputs (under QEMU carried to the rig over the I/O link).
use board_logic::mf::{Ax12Port, ServoPwm};
use heapless::spsc::{Consumer, Producer};

/// Bytes the aux RX interrupt can queue before the sequencer takes them: several status
/// packets (an AX-12 READ answer is 8 bytes).
pub const AX12_RX_QUEUE: usize = 64;

/// The AX-12 bus on the aux UART: the sequencer transmits from the idle loop, the aux RX
/// interrupt queues what the servos answer (and so wakes the idle loop at once). Under QEMU
/// the wire is a socket: there is no local echo to drop.
pub struct Ax12Uart {
    tx: bsp::UartTx,
    rx: Consumer<'static, u8, AX12_RX_QUEUE>,
}

impl Ax12Uart {
    pub fn new(tx: bsp::UartTx, rx: Consumer<'static, u8, AX12_RX_QUEUE>) -> Self {
        Ax12Uart { tx, rx }
    }
}

impl Ax12Port for Ax12Uart {
    fn send(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.tx.write_byte(b);
        }
    }

    fn recv(&mut self) -> Option<u8> {
        self.rx.dequeue()
    }
}

/// The aux RX interrupt's side: drains the UART into the queue. A full queue drops bytes;
/// the sequencer then sees a corrupted answer, retries, and reports the servo if it persists.
pub struct Ax12Rx {
    pub uart: bsp::UartRx,
    pub queue: Producer<'static, u8, AX12_RX_QUEUE>,
}

impl Ax12Rx {
    pub fn drain(&mut self) {
        // Cleared first: a byte arriving after the last read raises it again.
        self.uart.clear_rx_interrupt();
        while let Some(b) = self.uart.read() {
            let _ = self.queue.enqueue(b);
        }
    }
}

/// The six hobby-servo outputs; changes reach the hardware (under QEMU: the rig) at `flush`.
pub struct PwmOutputs {
    pwm: bsp::Pwm,
    pulses: [u16; bsp::PWM_CHANNELS],
    dirty: bool,
}

impl PwmOutputs {
    pub fn new(pwm: bsp::Pwm) -> Self {
        PwmOutputs {
            pwm,
            pulses: [0; bsp::PWM_CHANNELS],
            dirty: false,
        }
    }

    /// Sends the outputs if one changed since the last flush.
    pub fn flush(&mut self) {
        if self.dirty {
            self.dirty = false;
            self.pwm.set_all(&self.pulses);
        }
    }
}

impl ServoPwm for PwmOutputs {
    fn set_pulse(&mut self, channel: u8, pulse_tenth_us: u16) {
        if let Some(p) = self.pulses.get_mut(usize::from(channel)) {
            if *p != pulse_tenth_us {
                *p = pulse_tenth_us;
                self.dirty = true;
            }
        }
    }
}
