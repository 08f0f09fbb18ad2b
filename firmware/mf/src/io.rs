//! The MF board's outputs behind board-logic's traits: the AX-12 half-duplex bus on the aux
//! UART, and the six PWM outputs (under QEMU carried to the rig over the I/O link).
use board_logic::mf::{Ax12Port, ServoPwm};

/// The AX-12 bus on the aux UART. Under QEMU the wire is a socket: no local echo to drop.
pub struct Ax12Uart {
    uart: bsp::Uart,
}

impl Ax12Uart {
    pub fn new(uart: bsp::Uart) -> Self {
        Ax12Uart { uart }
    }
}

impl Ax12Port for Ax12Uart {
    fn send(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.uart.write_byte(b);
        }
    }

    fn recv(&mut self) -> Option<u8> {
        self.uart.read()
    }
}

/// The six hobby-servo outputs; changes reach the hardware (under QEMU: the rig) once per tick.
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
