//! The power board's pins on the LPC1347 (UM10524). Builds here; runs only on a real board.
//! Assumed wiring: the e-stop loop on PIO0_1 (pulled up: high = pressed, the button opened the
//! loop), its both edges on pin interrupt 0 (`INPUTS`); the battery divider on AD0 (PIO0_11);
//! the MOSFET driver's input on PIO0_7 (high = on); the alarm buzzer/LED on PIO0_8.
use super::{read, write, PDRUNCFG, SYSAHBCLKCTRL, SYSCON};
use crate::power::PowerInput;

const PINTSEL0: usize = SYSCON + 0x178;
const IOCON_PIO0_1: usize = 0x4004_4004;
const IOCON_PIO0_7: usize = 0x4004_401C;
const IOCON_PIO0_8: usize = 0x4004_4020;
const IOCON_PIO0_11: usize = 0x4004_402C;
const GPIO_DIR0: usize = 0x5000_2000;
const GPIO_PIN0: usize = 0x5000_2100;
const GPIO_SET0: usize = 0x5000_2200;
const GPIO_CLR0: usize = 0x5000_2280;
const PINT_BASE: usize = 0x4004_C000;
const PINT_ISEL: usize = PINT_BASE;
const PINT_SIENR: usize = PINT_BASE + 0x08;
const PINT_SIENF: usize = PINT_BASE + 0x14;
const PINT_IST: usize = PINT_BASE + 0x24;
const ADC_CR: usize = 0x4001_C000;
const ADC_GDR: usize = 0x4001_C004;

const ESTOP_PIN: u32 = 1;
const MOSFET_PIN: u32 = 7;
const ALARM_PIN: u32 = 8;
/// ADC clock 72 MHz / 5 = 14.4 MHz (at most 15.5 MHz), channel 0, start now.
const ADC_START: u32 = 1 | (4 << 8) | (1 << 24);
const ADC_DONE: u32 = 1 << 31;

/// The e-stop pin and the battery channel.
pub struct PowerPins {
    last_estop: Option<bool>,
}

/// The MOSFET and alarm outputs.
pub struct PowerOutputPins {
    last: Option<(bool, bool)>,
}

impl super::Board {
    /// The power board's pins and the bus UART.
    pub fn power_io(self) -> (super::Uart, PowerPins, PowerOutputPins) {
        write(
            SYSAHBCLKCTRL,
            read(SYSAHBCLKCTRL) | (1 << 6) | (1 << 13) | (1 << 19),
        ); // GPIO, ADC, PINT
        write(PDRUNCFG, read(PDRUNCFG) & !(1 << 4)); // power the ADC
        write(IOCON_PIO0_1, 0b10 << 3); // GPIO, pull-up
        write(IOCON_PIO0_7, 0);
        write(IOCON_PIO0_8, 0);
        write(IOCON_PIO0_11, 0x02); // AD0, analog mode (ADMODE = 0)
        write(GPIO_CLR0, (1 << MOSFET_PIN) | (1 << ALARM_PIN));
        write(
            GPIO_DIR0,
            read(GPIO_DIR0) | (1 << MOSFET_PIN) | (1 << ALARM_PIN),
        );
        write(PINTSEL0, ESTOP_PIN); // pin interrupt 0 = PIO0_1
        write(PINT_ISEL, read(PINT_ISEL) & !1); // edge sensitive
        write(PINT_SIENR, 1);
        write(PINT_SIENF, 1);
        write(ADC_CR, ADC_START);
        (
            self.bus,
            PowerPins { last_estop: None },
            PowerOutputPins { last: None },
        )
    }
}

impl crate::PowerInputs for PowerPins {
    fn next(&mut self) -> Option<PowerInput> {
        let pressed = read(GPIO_PIN0) & (1 << ESTOP_PIN) != 0;
        if self.last_estop != Some(pressed) {
            self.last_estop = Some(pressed);
            return Some(PowerInput::Estop { pressed });
        }
        let gdr = read(ADC_GDR);
        if gdr & ADC_DONE == 0 {
            return None;
        }
        write(ADC_CR, ADC_START);
        Some(PowerInput::BatteryAdc {
            counts: ((gdr >> 4) & 0x0FFF) as u16,
        })
    }

    fn clear_interrupt(&mut self) {
        write(PINT_IST, 1);
    }
}

impl crate::PowerSwitch for PowerOutputPins {
    fn set(&mut self, mosfet_on: bool, low_battery: bool) {
        if self.last == Some((mosfet_on, low_battery)) {
            return;
        }
        self.last = Some((mosfet_on, low_battery));
        for (pin, on) in [(MOSFET_PIN, mosfet_on), (ALARM_PIN, low_battery)] {
            write(if on { GPIO_SET0 } else { GPIO_CLR0 }, 1 << pin);
        }
    }
}
