//! A UART split into its two directions, so that an RX interrupt task can own the receiver
//! while the idle loop transmits (the MF board's AX-12 bus: the interrupt queues the servos'
//! answers, the sequencer in the idle loop sends instructions).
use crate::Uart;

/// The transmit half of a UART.
pub struct UartTx(Uart);

/// The receive half of a UART.
pub struct UartRx(Uart);

/// Splits `uart` into its transmit and receive halves.
pub fn split(uart: Uart) -> (UartTx, UartRx) {
    // SAFETY: the halves only touch their own direction (see `alias`).
    let rx = unsafe { uart.alias() };
    (UartTx(uart), UartRx(rx))
}

impl UartTx {
    /// Queues one byte, waiting while the transmitter is full.
    pub fn write_byte(&mut self, byte: u8) {
        self.0.write_byte(byte)
    }

    /// Waits until every queued byte has left the shift register.
    pub fn flush(&mut self) {
        self.0.flush()
    }
}

impl UartRx {
    /// The next received byte, if any.
    pub fn read(&mut self) -> Option<u8> {
        self.0.read()
    }

    /// Enables the receive interrupt.
    pub fn listen_rx(&mut self) {
        self.0.listen_rx()
    }

    /// Clears the receive interrupt; call after draining with [`read`](Self::read).
    pub fn clear_rx_interrupt(&mut self) {
        self.0.clear_rx_interrupt()
    }
}
