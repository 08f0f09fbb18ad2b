//! # Host models of the plant
//!
//! Deterministic models of what surrounds a board under test, driven by a time the caller
//! gives (µs since an arbitrary origin, `u64`): the same model runs in virtual time in tests
//! and in real time in the rig. No model reads a clock of its own; time never goes backwards
//! (an earlier `now_us` than the last one is treated as "no time elapsed").
//!
//! - [`ax12`]: an AX-12 servo answering Dynamixel protocol 1.0 from its real control table,
//!   and [`Ax12Bus`], the half-duplex bus of several of them with fault injection.
//! - [`pwm_servo`]: a hobby servo driven by a pulse width, slew-limited.
#![warn(missing_docs)]

pub mod ax12;
pub mod chassis;
pub mod pwm_servo;
pub mod rng;

pub use ax12::{Ax12, Ax12Bus, Ax12State, Fault};
pub use pwm_servo::{PwmServo, PwmServoConfig};
