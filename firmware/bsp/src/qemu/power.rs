//! The power board's pins under QEMU, over the I/O link: `Estop` and `BatteryAdc` from the rig
//! (drained from UART2's receive FIFO by the link's interrupt), `Power` to it.
use io_link::{FromBoard, ToBoard};

use super::Uart;
use crate::power::PowerInput;

/// The inputs as the rig sends them.
pub struct PowerLinkInputs {
    link: Uart,
    decoder: io_link::Decoder<ToBoard>,
}

impl PowerLinkInputs {
    pub(super) fn new(mut link: Uart) -> Self {
        link.listen_rx();
        PowerLinkInputs {
            link,
            decoder: io_link::Decoder::new(),
        }
    }
}

impl crate::PowerInputs for PowerLinkInputs {
    fn next(&mut self) -> Option<PowerInput> {
        while let Some(byte) = self.link.read() {
            match self.decoder.push(byte) {
                Some(Ok(ToBoard::Estop { pressed })) => return Some(PowerInput::Estop { pressed }),
                Some(Ok(ToBoard::BatteryAdc { counts })) => {
                    return Some(PowerInput::BatteryAdc { counts })
                }
                Some(Ok(_)) => {}
                Some(Err(e)) => defmt::warn!("I/O link: {}", e),
                None => {}
            }
        }
        None
    }

    fn clear_interrupt(&mut self) {
        self.link.clear_rx_interrupt();
    }
}

/// The MOSFET and the alarm, sent to the rig when one changes.
pub struct PowerLinkSwitch {
    link: Uart,
    last: Option<(bool, bool)>,
}

impl PowerLinkSwitch {
    pub(super) fn new(link: Uart) -> Self {
        PowerLinkSwitch { link, last: None }
    }
}

impl crate::PowerSwitch for PowerLinkSwitch {
    fn set(&mut self, mosfet_on: bool, low_battery: bool) {
        if self.last == Some((mosfet_on, low_battery)) {
            return;
        }
        self.last = Some((mosfet_on, low_battery));
        let mut buf = [0u8; io_link::MAX_FRAME];
        let msg = FromBoard::Power {
            mosfet_on,
            low_battery,
        };
        if let Ok(frame) = io_link::encode(&msg, &mut buf) {
            for &b in frame {
                self.link.write_byte(b);
            }
        }
    }
}
