//! The power board's pins: the emergency-stop input and the battery's ADC channel in, the
//! 30 A MOSFET's gate and the low-battery alarm out, behind two small traits so that the app
//! is the same on every chip. The `qemu` layer carries them over the I/O link
//! (`specs/io-link.md`: `Estop` and `BatteryAdc` in, `Power` out); the `lpc1347` layer reads
//! a GPIO pin and the ADC and drives two GPIO outputs.

/// One reading of the power board's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerInput {
    /// The emergency-stop button's level (read at boot and at each change).
    Estop {
        /// The button is pressed.
        pressed: bool,
    },
    /// A battery ADC conversion (counts of the 12-bit ADC).
    BatteryAdc {
        /// The reading.
        counts: u16,
    },
}

/// The power board's inputs.
pub trait PowerInputs {
    /// The next reading that arrived, without blocking; `None` once there is none. Call it
    /// from the inputs' interrupt (`INPUTS`) until `None`, and from the periodic path.
    fn next(&mut self) -> Option<PowerInput>;
    /// Clears the inputs' interrupt; call it before draining with [`next`](Self::next).
    fn clear_interrupt(&mut self);
}

/// The power board's outputs.
pub trait PowerSwitch {
    /// Drives the MOSFET gate and the alarm (the implementation acts only on a change).
    fn set(&mut self, mosfet_on: bool, low_battery: bool);
}
