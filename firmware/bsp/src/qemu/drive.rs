//! The MF board's drive I/O under QEMU, over the I/O link: `Encoders` from the rig (drained
//! from UART2's receive FIFO whenever the app asks for the counts), `Motors` to it.
use io_link::{FromBoard, ToBoard};

use super::Uart;

/// The encoder counters as the rig last pushed them.
pub struct EncoderInputs {
    link: Uart,
    decoder: io_link::Decoder<ToBoard>,
    latest: Option<(i32, i32)>,
}

impl EncoderInputs {
    pub(super) fn new(link: Uart) -> Self {
        EncoderInputs {
            link,
            decoder: io_link::Decoder::new(),
            latest: None,
        }
    }
}

impl crate::Encoders for EncoderInputs {
    fn counts(&mut self) -> Option<(i32, i32)> {
        while let Some(byte) = self.link.read() {
            match self.decoder.push(byte) {
                Some(Ok(ToBoard::Encoders { left, right })) => self.latest = Some((left, right)),
                Some(Ok(_)) => {}
                Some(Err(e)) => defmt::warn!("I/O link: {}", e),
                None => {}
            }
        }
        self.latest
    }
}

/// The motor duties, sent to the rig when one changes.
pub struct MotorOutputs {
    link: Uart,
    last: Option<(i16, i16)>,
}

impl MotorOutputs {
    pub(super) fn new(link: Uart) -> Self {
        MotorOutputs { link, last: None }
    }
}

impl crate::Motors for MotorOutputs {
    fn set(&mut self, left: i16, right: i16) {
        let full = io_link::DUTY_FULL_SCALE;
        let duties = (left.clamp(-full, full), right.clamp(-full, full));
        if self.last == Some(duties) {
            return;
        }
        self.last = Some(duties);
        let mut buf = [0u8; io_link::MAX_FRAME];
        let msg = FromBoard::Motors {
            left: duties.0,
            right: duties.1,
        };
        if let Ok(frame) = io_link::encode(&msg, &mut buf) {
            for &b in frame {
                self.link.write_byte(b);
            }
        }
    }
}
