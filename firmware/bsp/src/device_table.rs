//! `device_table!`: the minimal "device crate" RTIC needs for a chip without a usable PAC.
//!
//! RTIC's `#[app(device = ...)]` needs an `Interrupt` enum implementing
//! [`cortex_m::interrupt::InterruptNumber`], `NVIC_PRIO_BITS`, and a vector table whose entries
//! default to `DefaultHandler` (the chip's `device.x`, selected by `build.rs`). The crates.io
//! PACs for the LPC176x and LPC13Uxx are unmaintained or target other family members, the
//! board-support layer only touches a handful of registers, and generating the table here lets
//! every chip name its UART interrupts by role (`BUS_UART`, `AUX_UART`), so we generate it for
//! every chip, QEMU's lm3s6965 included.

/// Generates `Interrupt`, `NVIC_PRIO_BITS`, `Peripherals` and the interrupt vector table.
/// Reserved vector slots are written as `_`.
macro_rules! device_table {
    (prio_bits: $bits:expr, vectors: [$($name:tt),* $(,)?]) => {
        /// Number of NVIC priority bits implemented by this chip.
        pub const NVIC_PRIO_BITS: u8 = $bits;

        device_table!(@enum [] 0u16; $($name),*);

        /// Device peripherals: register blocks are reached through the board-support modules,
        /// so this only exists for RTIC's `peripherals = true`.
        pub struct Peripherals {
            _private: (),
        }

        impl Peripherals {
            /// # Safety
            /// Only RTIC's generated `init` calls this, once.
            pub unsafe fn steal() -> Self {
                Peripherals { _private: () }
            }
        }

        #[allow(non_snake_case)]
        extern "C" {
            $(device_table!(@decl $name);)*
        }

        /// One entry of the interrupt vector table: a handler or a reserved slot.
        #[doc(hidden)]
        pub union Vector {
            _handler: unsafe extern "C" fn(),
            _reserved: u32,
        }

        /// The interrupt vector table, placed after the core exceptions by cortex-m-rt.
        #[doc(hidden)]
        #[link_section = ".vector_table.interrupts"]
        #[no_mangle]
        #[used]
        pub static __INTERRUPTS: [Vector; 0 $(+ device_table!(@one $name))*] = [
            $(device_table!(@vector $name)),*
        ];
    };
    (@one $name:tt) => { 1 };
    (@decl _) => {};
    (@decl $name:ident) => { fn $name(); };
    (@vector _) => { Vector { _reserved: 0 } };
    (@vector $name:ident) => { Vector { _handler: $name } };
    (@enum [$($done:tt)*] $n:expr; ) => {
        /// The chip's interrupts, numbered as in its user manual.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[allow(non_camel_case_types, clippy::upper_case_acronyms, missing_docs)]
        #[repr(u16)]
        pub enum Interrupt { $($done)* }

        /// RTIC looks interrupts up under this name (as in svd2rust PACs).
        pub use self::Interrupt as interrupt;

        unsafe impl cortex_m::interrupt::InterruptNumber for Interrupt {
            #[inline(always)]
            fn number(self) -> u16 {
                self as u16
            }
        }
    };
    (@enum [$($done:tt)*] $n:expr; _ $(, $rest:tt)*) => {
        device_table!(@enum [$($done)*] $n + 1; $($rest),*);
    };
    (@enum [$($done:tt)*] $n:expr; $name:ident $(, $rest:tt)*) => {
        device_table!(@enum [$($done)* $name = $n,] $n + 1; $($rest),*);
    };
}
