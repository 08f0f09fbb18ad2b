//! The ARM PL011 UART of the lm3s6965 (three instances), as QEMU models it.
//!
//! QEMU does not model baud timing: bytes move as fast as the host socket carries them. Its RX
//! interrupt fires only when the FIFO goes from empty to non-empty, so the handler must drain
//! the FIFO ([`Pl011::read`] until `None`) before it returns.
use core::ptr::{read_volatile, write_volatile};

const DR: usize = 0x000;
const FR: usize = 0x018;
const IBRD: usize = 0x024;
const FBRD: usize = 0x028;
const LCRH: usize = 0x02C;
const CTL: usize = 0x030;
const IM: usize = 0x038;
const ICR: usize = 0x044;

const FR_RXFE: u32 = 1 << 4;
const FR_TXFF: u32 = 1 << 5;
const FR_BUSY: u32 = 1 << 3;
const LCRH_FEN: u32 = 1 << 4;
const LCRH_WLEN8: u32 = 0b11 << 5;
const CTL_UARTEN: u32 = 1 << 0;
const CTL_TXE: u32 = 1 << 8;
const CTL_RXE: u32 = 1 << 9;
const INT_RX: u32 = 1 << 4;
const INT_RT: u32 = 1 << 6;

/// The system-control register that gates the UART clocks (RCGC1).
const SYSCTL_RCGC1: usize = 0x400F_E104;

/// One PL011 instance, owned by exactly one driver.
pub struct Pl011 {
    base: usize,
}

impl Pl011 {
    /// A second handle on the same registers, for [`crate::split`].
    ///
    /// # Safety
    /// The two handles must drive disjoint directions (one only transmits, the other only
    /// receives): the TX and RX paths of the UART share no state.
    pub(crate) unsafe fn alias(&self) -> Self {
        Pl011 { base: self.base }
    }

    /// UART0..UART2 base addresses on the lm3s6965.
    const BASES: [usize; 3] = [0x4000_C000, 0x4000_D000, 0x4000_E000];

    /// Enables and configures UART `index` (0..=2) for 8N1 at `baud` from `clock_hz`.
    ///
    /// # Safety
    /// Call once per index: the returned value owns the peripheral.
    pub(crate) unsafe fn new(index: usize, clock_hz: u32, baud: u32) -> Self {
        let base = Self::BASES[index];
        let rcgc1 = SYSCTL_RCGC1 as *mut u32;
        write_volatile(rcgc1, read_volatile(rcgc1) | (1 << index));
        let uart = Pl011 { base };
        uart.write_reg(CTL, 0);
        // Baud divisor = clock / (16 × baud), in 16.6 fixed point; at least 1.
        let div64 = ((u64::from(clock_hz) * 4) / u64::from(baud.max(1))).max(64);
        uart.write_reg(IBRD, (div64 >> 6) as u32);
        uart.write_reg(FBRD, (div64 & 0x3F) as u32);
        uart.write_reg(LCRH, LCRH_WLEN8 | LCRH_FEN);
        uart.write_reg(ICR, 0x7FF);
        uart.write_reg(CTL, CTL_UARTEN | CTL_TXE | CTL_RXE);
        uart
    }

    fn reg(&self, offset: usize) -> *mut u32 {
        (self.base + offset) as *mut u32
    }

    fn write_reg(&self, offset: usize, value: u32) {
        // SAFETY: `base` is one of the PL011 blocks and `offset` one of its registers.
        unsafe { write_volatile(self.reg(offset), value) }
    }

    fn read_reg(&self, offset: usize) -> u32 {
        // SAFETY: as for `write_reg`.
        unsafe { read_volatile(self.reg(offset)) }
    }

    /// Queues one byte, waiting while the TX FIFO is full.
    pub fn write_byte(&mut self, byte: u8) {
        while self.read_reg(FR) & FR_TXFF != 0 {}
        self.write_reg(DR, u32::from(byte));
    }

    /// Waits until every queued byte has left the shift register.
    pub fn flush(&mut self) {
        while self.read_reg(FR) & FR_BUSY != 0 {}
    }

    /// The next received byte, if any. Line errors (bits 8..11 of DR) drop the byte.
    pub fn read(&mut self) -> Option<u8> {
        loop {
            if self.read_reg(FR) & FR_RXFE != 0 {
                return None;
            }
            let data = self.read_reg(DR);
            if data & 0xF00 == 0 {
                return Some(data as u8);
            }
        }
    }

    /// Enables the receive (and receive-timeout) interrupt.
    pub fn listen_rx(&mut self) {
        self.write_reg(IM, INT_RX | INT_RT);
    }

    /// Clears the receive interrupt flags. Call it *before* draining the FIFO: QEMU's PL011
    /// raises the interrupt when the FIFO goes from empty to non-empty, so a byte arriving
    /// after the last read raises it again; cleared after the drain, that byte's interrupt
    /// would be lost and the byte would wait for the next one (bytes reach a board at any
    /// time on the host clock; under the lockstep only while it is parked).
    pub fn clear_rx_interrupt(&mut self) {
        self.write_reg(ICR, INT_RX | INT_RT);
    }
}
