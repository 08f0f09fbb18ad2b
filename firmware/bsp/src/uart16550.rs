//! The NXP 16550-style UART of the LPC176x and LPC13Uxx (same register layout).
use core::ptr::{read_volatile, write_volatile};

const RBR_THR_DLL: usize = 0x00;
const IER_DLM: usize = 0x04;
const FCR: usize = 0x08;
const LCR: usize = 0x0C;
const LSR: usize = 0x14;
const FDR: usize = 0x28;

const LCR_8N1: u32 = 0b11;
const LCR_DLAB: u32 = 1 << 7;
const LSR_RDR: u32 = 1 << 0;
const LSR_THRE: u32 = 1 << 5;
const LSR_TEMT: u32 = 1 << 6;
const LSR_ERRORS: u32 = 0b1110; // overrun, parity, framing
const IER_RBR: u32 = 1 << 0;

/// One UART instance, owned by exactly one driver.
pub struct Uart16550 {
    base: usize,
}

/// Divisor and fractional-divider settings for one baud rate: baud =
/// pclk / (16 × divisor × (1 + divaddval / mulval)).
#[derive(Clone, Copy)]
pub(crate) struct Divisor {
    pub divisor: u16,
    pub divaddval: u8,
    pub mulval: u8,
}

impl Divisor {
    /// Searches the fractional divider table for the closest setting.
    pub(crate) fn for_baud(pclk_hz: u32, baud: u32) -> Self {
        let mut best = Divisor {
            divisor: 1,
            divaddval: 0,
            mulval: 1,
        };
        let mut best_err = u64::MAX;
        for mulval in 1u8..=15 {
            for divaddval in 0u8..mulval {
                // divisor = pclk × mulval / (16 × baud × (mulval + divaddval)), rounded.
                let den = 16 * u64::from(baud.max(1)) * u64::from(mulval + divaddval);
                let num = u64::from(pclk_hz) * u64::from(mulval);
                let divisor = ((num + den / 2) / den).clamp(1, 0xFFFF);
                let actual = num / (16 * divisor * u64::from(mulval + divaddval));
                let err = actual.abs_diff(u64::from(baud));
                if err < best_err {
                    best_err = err;
                    best = Divisor {
                        divisor: divisor as u16,
                        divaddval,
                        mulval,
                    };
                }
            }
        }
        best
    }
}

impl Uart16550 {
    /// A second handle on the same registers, for [`crate::split`].
    ///
    /// # Safety
    /// The two handles must drive disjoint directions (one only transmits, the other only
    /// receives): the TX and RX paths of the UART share no state.
    pub(crate) unsafe fn alias(&self) -> Self {
        Uart16550 { base: self.base }
    }

    /// Configures the UART at `base` for 8N1 with `div`, FIFOs enabled.
    ///
    /// # Safety
    /// `base` must be a UART block whose clock and pins are already enabled; call once.
    pub(crate) unsafe fn new(base: usize, div: Divisor) -> Self {
        let uart = Uart16550 { base };
        uart.write_reg(LCR, LCR_8N1 | LCR_DLAB);
        uart.write_reg(RBR_THR_DLL, u32::from(div.divisor & 0xFF));
        uart.write_reg(IER_DLM, u32::from(div.divisor >> 8));
        uart.write_reg(LCR, LCR_8N1);
        uart.write_reg(FDR, u32::from(div.divaddval) | (u32::from(div.mulval) << 4));
        uart.write_reg(FCR, 0b111); // enable and reset both FIFOs, RX trigger at 1 byte
        uart
    }

    fn write_reg(&self, offset: usize, value: u32) {
        // SAFETY: `base` is a UART block and `offset` one of its registers.
        unsafe { write_volatile((self.base + offset) as *mut u32, value) }
    }

    fn read_reg(&self, offset: usize) -> u32 {
        // SAFETY: as for `write_reg`.
        unsafe { read_volatile((self.base + offset) as *const u32) }
    }

    /// Queues one byte, waiting while the transmit holding register is full.
    pub fn write_byte(&mut self, byte: u8) {
        while self.read_reg(LSR) & LSR_THRE == 0 {}
        self.write_reg(RBR_THR_DLL, u32::from(byte));
    }

    /// Waits until every queued byte has left the shift register.
    pub fn flush(&mut self) {
        while self.read_reg(LSR) & LSR_TEMT == 0 {}
    }

    /// The next received byte, if any. Bytes with a line error are dropped.
    pub fn read(&mut self) -> Option<u8> {
        loop {
            let lsr = self.read_reg(LSR);
            if lsr & LSR_RDR == 0 {
                return None;
            }
            let byte = self.read_reg(RBR_THR_DLL) as u8;
            if lsr & LSR_ERRORS == 0 {
                return Some(byte);
            }
        }
    }

    /// Enables the receive-data interrupt.
    pub fn listen_rx(&mut self) {
        self.write_reg(IER_DLM, IER_RBR);
    }

    /// Nothing to clear: reading RBR until empty clears the 16550 receive interrupt.
    pub fn clear_rx_interrupt(&mut self) {}
}
