//! The IA board's panel and beacon in, its LEDs out, behind two small traits so that the app
//! is the same on every chip. The `qemu` layer carries them over the I/O link
//! (`specs/io-link.md`: `Panel` and `Beacon` in, `Leds` out); the `lpc1769` layer reads GPIO
//! pins and the ADC and drives eight GPIO outputs.
//!
//! The beacon is an input of the IA board, not a node of the bus: the beacon receiver is
//! wired to the IA (the only board that uses the opponents' positions), and putting it on the
//! RS485 bus would cost the poll cycle a slot and the positions up to a cycle of age.

pub use io_link::{Panel, MAX_BEACONS};

/// One reading of the IA board's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanelInput {
    /// The panel changed (read at boot and at each change).
    Panel(Panel),
    /// The beacon's latest positions of the opponents (mm); `count` of them are meaningful.
    Beacon {
        /// How many.
        count: u8,
        /// Their centres.
        positions: [(i16, i16); MAX_BEACONS],
    },
}

/// The IA board's inputs.
pub trait PanelInputs {
    /// The next reading, without blocking; `None` once there is none. Call it from the idle
    /// loop until `None`.
    fn next(&mut self) -> Option<PanelInput>;
    /// Whether a reading waits for [`next`](Self::next) (the idle loop does not sleep then).
    /// Inputs read as pins are sampled at every wake-up (the 1 kHz tick at least): none waits.
    fn pending(&self) -> bool {
        false
    }
}

/// The IA board's LEDs.
pub trait Leds {
    /// Lights LED n for bit n (the implementation acts only on a change).
    fn set(&mut self, bits: u8);
}
