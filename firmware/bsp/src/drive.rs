//! The MF board's drive I/O: the two encoder counters and the two DC motor duties, behind two
//! small traits so that the app's control step is the same on every chip. The `qemu` layer
//! carries them over the I/O link (`specs/io-link.md`: `Encoders` in, `Motors` out); the
//! `lpc1769` layer reads the QEI and a capture-decoded quadrature input and drives the MCPWM.

/// The two encoder counters.
pub trait Encoders {
    /// The counters (left, right): quadrature counts since reset, wrapping, positive when
    /// the wheel rolls forward; `None` while there is no reading yet (under QEMU: the rig has
    /// sent none, e.g. the scenario has no chassis). Call it often: under QEMU it also drains
    /// the link's receive FIFO.
    fn counts(&mut self) -> Option<(i32, i32)>;
}

/// The two H-bridges.
pub trait Motors {
    /// Sets both duties in 1/10000 of the battery voltage (`-10000..=10000`, clamped;
    /// positive drives that side forward).
    fn set(&mut self, left: i16, right: i16);
}
