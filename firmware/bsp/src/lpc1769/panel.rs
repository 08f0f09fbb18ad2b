//! The IA board's panel and LEDs on the LPC1769 (UM10360). Builds here; runs only on a real
//! board. Assumed wiring (adjust to the schematic): the start jack on P1.18 (pulled up: low =
//! inserted), the colour switch on P1.19 (low = green), the small/big jumper on P1.20 (low =
//! big), the push button and the two free buttons on P1.21..P1.23 (low = pressed), the
//! strategy potentiometer on AD0.0 (P0.23), eight LEDs on P1.24..P1.31 (high = lit). The
//! beacon receiver's link is not wired yet: no beacon reading comes from this layer.
use super::{modify, read, write, PCONP, PINSEL1};
use crate::panel::{Panel, PanelInput};

const FIO1DIR: usize = 0x2009_C020;
const FIO1PIN: usize = 0x2009_C034;
const FIO1SET: usize = 0x2009_C038;
const FIO1CLR: usize = 0x2009_C03C;
const AD0CR: usize = 0x4003_4000;
const AD0GDR: usize = 0x4003_4004;
/// Channel 0, CLKDIV 2 (PCLK 30 MHz / 3 = 10 MHz, at most 13), powered, start now.
const ADC_START: u32 = 1 | (2 << 8) | (1 << 21) | (1 << 24);
const ADC_DONE: u32 = 1 << 31;
const LEDS_SHIFT: u32 = 24;

/// The panel's pins and the potentiometer.
pub struct PanelPins {
    last: Option<Panel>,
    pot: u16,
}

/// The inputs' interrupt side: nothing to do, the pins are read by the idle loop (no GPIO
/// interrupt is enabled, so `INPUTS` never fires).
pub struct PanelPinsRx {
    _private: (),
}

impl PanelPinsRx {
    /// Nothing queued here: the pins are read when polled.
    pub fn drain(&mut self) {}
}

/// The eight LEDs.
pub struct LedPins {
    last: Option<u8>,
}

impl super::Board {
    /// The IA board's panel and LEDs; and the bus and aux UARTs.
    pub fn ia_io(self) -> (super::Uart, super::Uart, PanelPinsRx, PanelPins, LedPins) {
        modify(PCONP, |v| v | (1 << 12)); // power the ADC
        modify(PINSEL1, |v| (v & !(0b11 << 14)) | (0b01 << 14)); // P0.23 = AD0.0
        modify(FIO1DIR, |v| (v & !(0x3F << 18)) | (0xFF << LEDS_SHIFT));
        write(FIO1CLR, 0xFF << LEDS_SHIFT);
        write(AD0CR, ADC_START);
        (
            self.bus,
            self.aux,
            PanelPinsRx { _private: () },
            PanelPins { last: None, pot: 0 },
            LedPins { last: None },
        )
    }
}

impl crate::PanelInputs for PanelPins {
    fn next(&mut self) -> Option<PanelInput> {
        let gdr = read(AD0GDR);
        if gdr & ADC_DONE != 0 {
            self.pot = ((gdr >> 4) & 0x0FFF) as u16;
            write(AD0CR, ADC_START);
        }
        let pins = read(FIO1PIN);
        let low = |bit: u32| pins & (1 << bit) == 0;
        let panel = Panel {
            jack_inserted: low(18),
            colour_green: low(19),
            strategy_pot: self.pot,
            big_robot: low(20),
            buttons: u8::from(low(21)) | (u8::from(low(22)) << 1) | (u8::from(low(23)) << 2),
        };
        if self.last == Some(panel) {
            return None;
        }
        self.last = Some(panel);
        Some(PanelInput::Panel(panel))
    }
}

impl crate::Leds for LedPins {
    fn set(&mut self, bits: u8) {
        if self.last == Some(bits) {
            return;
        }
        self.last = Some(bits);
        write(FIO1SET, u32::from(bits) << LEDS_SHIFT);
        write(FIO1CLR, u32::from(!bits) << LEDS_SHIFT);
    }
}
