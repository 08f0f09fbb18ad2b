//! QEMU `lm3s6965evb` (Cortex-M3): the board-support layer that boots here.
//!
//! UART use (QEMU maps its `-serial` options to UART0, UART1, UART2 in order):
//! - UART0: the RS485 bus;
//! - UART1: the auxiliary port (MF: the AX-12 half-duplex bus; IA: the XBee);
//! - UART2: the I/O link to the rig (straps at boot; see `specs/io-link.md`).
//!
//! Logs go through defmt over semihosting to QEMU's stdout, one host write per frame (`log.rs`);
//! the rig decodes them with the ELF's table. Exit goes through semihosting too, so QEMU's exit code is
//! the firmware's.
mod drive;
mod log;
mod panel;
mod pl011;
mod power;

pub use drive::{EncoderInputs, MotorOutputs};
pub use panel::{LedsLink, PanelLink, PanelLinkRx};
pub use power::{PowerLinkInputs, PowerLinkSwitch};

use io_link::{BoardKind, FromBoard, Straps, ToBoard};

/// The minimal device table RTIC needs, numbered as the lm3s6965's vector table; the UARTs
/// are named by their role on the board so that apps bind the same names on every chip.
pub mod pac {
    device_table!(prio_bits: 3, vectors: [
        GPIOA, GPIOB, GPIOC, GPIOD, GPIOE, BUS_UART, AUX_UART, SSI0, I2C0, PWM_FAULT,
        PWM_GENERATOR_0, PWM_GENERATOR_1, PWM_GENERATOR_2, QEI0, ADC0_SEQUENCE_0, ADC0_SEQUENCE_1,
        ADC0_SEQUENCE_2, ADC0_SEQUENCE_3, WATCHDOG_TIMER_0, TIMER_0A, TIMER_0B, TIMER_1A,
        TIMER_1B, TIMER_2A, TIMER_2B, ANALOG_COMPARATOR_0, ANALOG_COMPARATOR_1, _, SYSTEM_CONTROL,
        FLASH_MEMORY_CONTROL, GPIOF, GPIOG, _, INPUTS, _, TIMER_3A, TIMER_3B, I2C1, QEI1, _, _,
        _, ETHERNET, HIBERNATION,
    ]);
}
pub use pl011::Pl011 as Uart;

/// The chip this layer drives, as logged at boot.
pub const CHIP: &str = "lm3s6965 (QEMU)";

/// Core clock at reset: the 12 MHz crystal path is not modelled; QEMU's RCC gives
/// 200 MHz / (SYSDIV + 1) = 12.5 MHz with the reset value of SYSDIV.
pub const CORE_CLOCK_HZ: u32 = 12_500_000;

/// How long the board waits for its straps from the rig before taking the defaults.
pub const STRAPS_TIMEOUT_US: u64 = 2_000_000;

/// The peripherals a board binary works with.
pub struct Board {
    /// The RS485 bus (UART0).
    pub bus: Uart,
    /// The auxiliary serial port (UART1): AX-12 bus on MF, XBee on IA.
    pub aux: Uart,
    /// The I/O link (UART2).
    link: Uart,
}

/// Brings up the clock, the time base and the UARTs.
pub fn init(syst: cortex_m::peripheral::SYST, bus_baud: u32, aux_baud: u32) -> Board {
    // QEMU derives the SysTick clock from RCC only when RCC is written: write back its reset
    // value so the core clock (and SysTick) runs at 12.5 MHz.
    const SYSCTL_RCC: *mut u32 = 0x400F_E060 as *mut u32;
    // SAFETY: RCC is the lm3s6965 run-mode clock configuration register.
    unsafe { core::ptr::write_volatile(SYSCTL_RCC, core::ptr::read_volatile(SYSCTL_RCC)) };
    crate::time::start(syst, CORE_CLOCK_HZ);
    // SAFETY: `init` runs once, from RTIC's init; each UART index is taken once.
    unsafe {
        Board {
            bus: Uart::new(0, CORE_CLOCK_HZ, bus_baud),
            aux: Uart::new(1, CORE_CLOCK_HZ, aux_baud),
            link: Uart::new(2, CORE_CLOCK_HZ, 1_000_000),
        }
    }
}

impl Board {
    /// Reads the board's straps. Under QEMU they come from the rig over the I/O link: the
    /// board says `Hello`, then waits up to [`STRAPS_TIMEOUT_US`] for a `Straps` message; without
    /// one (QEMU started by hand, no rig) it logs a warning and returns all-zero straps.
    pub fn read_straps(&mut self, kind: BoardKind) -> Straps {
        let mut buf = [0u8; io_link::MAX_FRAME];
        if let Ok(frame) = io_link::encode(&FromBoard::Hello { kind }, &mut buf) {
            for &b in frame {
                self.link.write_byte(b);
            }
        }
        let mut decoder = io_link::Decoder::<ToBoard>::new();
        let start = crate::time::now_us();
        while crate::time::now_us().wrapping_sub(start) < STRAPS_TIMEOUT_US {
            while let Some(byte) = self.link.read() {
                match decoder.push(byte) {
                    Some(Ok(ToBoard::Straps(straps))) => return straps,
                    Some(Ok(ToBoard::IdleWithWfi)) => {
                        IDLE_WITH_WFI.store(true, core::sync::atomic::Ordering::Relaxed);
                        defmt::info!("idle with wfi: the rig's clock follows a sleep");
                    }
                    Some(Ok(_)) => {}
                    Some(Err(e)) => defmt::warn!("I/O link: {}", e),
                    None => {}
                }
            }
            // Poll, without `wfi`: the rig has not said yet whether its clock follows a
            // sleep (see `wait_for_interrupt`). RTIC's init runs with interrupts masked, so
            // the tick is taken by hand.
            crate::time::tick_while_masked();
        }
        defmt::warn!("no straps from the rig within 2 s: using defaults (all switches off)");
        Straps::default()
    }
}

/// The six hobby-servo PWM outputs. QEMU models none, so they travel to the rig over the
/// I/O link as `FromBoard::Pwm`.
pub struct Pwm {
    link: Uart,
}

impl Pwm {
    /// Sets all six pulse widths (0.1 µs units, 0 = off).
    pub fn set_all(&mut self, pulses: &[u16; io_link::PWM_CHANNELS]) {
        let mut buf = [0u8; io_link::MAX_FRAME];
        if let Ok(frame) = io_link::encode(&FromBoard::Pwm { pulses: *pulses }, &mut buf) {
            for &b in frame {
                self.link.write_byte(b);
            }
        }
    }
}

impl Board {
    /// The MF board's encoder counters and motor duties (after `read_straps`), over the I/O
    /// link: the counters are read from the link's receive side, which nothing else reads
    /// after the straps; the duties go out on its transmit side, from the same context as the
    /// PWM outputs (the app's idle loop), so frames never interleave.
    pub fn drive_io(&self) -> (EncoderInputs, MotorOutputs) {
        // SAFETY: after `read_straps` the link's receiver is only read by `EncoderInputs`,
        // and its transmitter is written from one context (see above).
        let (rx, tx) = unsafe { (self.link.alias(), self.link.alias()) };
        (EncoderInputs::new(rx), MotorOutputs::new(tx))
    }

    /// The power board's pins (after `read_straps`), over the I/O link: the inputs on its
    /// receive side, whose interrupt (`INPUTS`) this enables, the outputs on its transmit
    /// side; and the bus UART.
    pub fn power_io(self) -> (Uart, PowerLinkInputs, PowerLinkSwitch) {
        // SAFETY: after `read_straps` the link's receiver is only read by the inputs and its
        // transmitter only written by the switch.
        let rx = unsafe { self.link.alias() };
        (
            self.bus,
            PowerLinkInputs::new(rx),
            PowerLinkSwitch::new(self.link),
        )
    }

    /// Splits the board (after `read_straps`) into bus UART, aux UART and PWM outputs.
    pub fn into_parts(self) -> (Uart, Uart, Pwm) {
        (self.bus, self.aux, Pwm { link: self.link })
    }
}

/// Set when the rig said [`ToBoard::IdleWithWfi`]: its clock follows a `wfi`.
static IDLE_WITH_WFI: core::sync::atomic::AtomicBool = core::sync::atomic::AtomicBool::new(false);

/// Waits until an interrupt has been taken, as `wfi` does on the real chips.
///
/// When the rig said [`ToBoard::IdleWithWfi`] it is a `wfi`: on the host clock QEMU sleeps in
/// real time until the next interrupt; under the lockstep the rig's plugin keeps the one clock
/// across the jump QEMU makes to the next deadline (`rig/qemu-lockstep`'s `sleep`).
///
/// Otherwise (a lockstep plugin that cannot follow a sleep) the board idles by polling, as a
/// real chip that never sleeps would: it marks the word just below the stack pointer and spins
/// until the exception entry of any interrupt overwrites it with the stacked frame (that word
/// is the stacked return address, or xPSR when the frame was realigned: neither can be all
/// ones). The loop is three instructions reading RAM.
#[inline(always)]
pub fn wait_for_interrupt() {
    if IDLE_WITH_WFI.load(core::sync::atomic::Ordering::Relaxed) {
        cortex_m::asm::wfi();
        return;
    }
    // SAFETY: the word below SP is free (Arm has no red zone: interrupts stack there anyway);
    // the loop touches no other memory.
    unsafe {
        core::arch::asm!(
            "mvn {mark}, #0",
            "str {mark}, [sp, #-8]",
            "2:",
            "ldr {seen}, [sp, #-8]",
            "cmp {seen}, {mark}",
            "beq 2b",
            mark = out(reg) _,
            seen = out(reg) _,
            options(nostack),
        );
    }
}

/// Sleeps (`wfi`) unless `busy()` holds, checked with interrupts masked so that an interrupt
/// taken after the check still wakes the sleep (a pending interrupt ends a `wfi` even while
/// PRIMASK masks it; it is taken once this returns). For a loop that has work of its own
/// between interrupts (the IA's): where the board idles by polling (see
/// [`wait_for_interrupt`]) it returns at once, and the loop spins as it did.
#[inline(always)]
pub fn sleep_unless(busy: impl FnOnce() -> bool) {
    if IDLE_WITH_WFI.load(core::sync::atomic::Ordering::Relaxed) {
        cortex_m::interrupt::free(|_| {
            if !busy() {
                cortex_m::asm::wfi();
            }
        });
    }
}

/// Ends the run: QEMU exits with status 0 on `success`, 1 otherwise.
pub fn exit(success: bool) -> ! {
    semihosting::process::exit(if success { 0 } else { 1 })
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    defmt::error!("panic: {}", defmt::Display2Format(info));
    semihosting::process::exit(101)
}

#[cortex_m_rt::exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    defmt::error!("hard fault at pc={=u32:#010x}", frame.pc());
    semihosting::process::exit(102)
}
