//! The rig's end of a QEMU board's I/O link (`specs/io-link.md`): it answers the board's
//! `Hello` with its straps, passes PWM outputs to the plant and, for the board that drives
//! the chassis, its `Motors` to the model and the model's `Encoders` back every
//! `ENCODER_PERIOD_US`, in virtual time; for the power board, the e-stop button's changes, the
//! battery's ADC reading every `BATTERY_PERIOD_US`, and its MOSFET back to the plant; for the
//! IA board of a match, its panel's changes, the beacon every `BEACON_PERIOD_US`, and its
//! LEDs back to the plant.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use io_link::{FromBoard, Straps, ToBoard};

use crate::chassis_plant::ChassisPlant;
use crate::match_plant::MatchPlant;
use crate::plant::Plant;
use crate::power_plant::PowerPlant;

/// The rig's side of one board's link.
pub struct LinkPeer {
    address: u8,
    straps: Straps,
    decoder: io_link::Decoder<FromBoard>,
    out: Vec<u8>,
    plant: Arc<Mutex<Plant>>,
    /// Set once the board has said `Hello` (and the straps are on their way): the rig's end
    /// of the link has nothing more to say.
    pub hello: Arc<AtomicBool>,
    /// The chassis this board drives, if any.
    chassis: Option<Arc<Mutex<ChassisPlant>>>,
    /// When the next `Encoders` is due (ns), once the straps are sent.
    next_push_ns: Option<u64>,
    /// The battery and e-stop this board (the power board) reads, if any.
    power: Option<Arc<Mutex<PowerPlant>>>,
    /// When the next `BatteryAdc` is due (ns), once the straps are sent.
    next_battery_ns: Option<u64>,
    /// The panel, the opponents and the LEDs of this board (the IA), if any.
    match_plant: Option<Arc<Mutex<MatchPlant>>>,
    /// When the next `Beacon` is due (ns), once the straps are sent.
    next_beacon_ns: Option<u64>,
    /// Tell the board it may idle in `wfi` (before its straps).
    wfi: bool,
}

impl LinkPeer {
    /// The link of the board at `address` with `straps`, feeding `plant`.
    pub fn new(
        address: u8,
        straps: Straps,
        plant: Arc<Mutex<Plant>>,
        chassis: Option<Arc<Mutex<ChassisPlant>>>,
    ) -> Self {
        LinkPeer {
            address,
            straps,
            decoder: io_link::Decoder::new(),
            out: Vec::new(),
            plant,
            hello: Arc::default(),
            chassis,
            next_push_ns: None,
            power: None,
            next_battery_ns: None,
            match_plant: None,
            next_beacon_ns: None,
            wfi: false,
        }
    }

    /// Tells the board, before its straps, that it may idle in `wfi` (the rig's clock
    /// follows its sleeps).
    pub fn with_wfi(mut self, wfi: bool) -> Self {
        self.wfi = wfi;
        self
    }

    /// The link of the IA board, which reads `plant`'s panel and beacon and drives its LEDs.
    pub fn with_match(mut self, plant: Arc<Mutex<MatchPlant>>) -> Self {
        self.match_plant = Some(plant);
        self
    }

    /// The IA's inputs due by `now_ns`: the panel's changes, then the beacon.
    fn match_inputs(&mut self, now_ns: u64) {
        let Some(m) = self.match_plant.clone() else {
            return;
        };
        let mut m = lock(&m);
        if let Some(panel) = m.take_change(now_ns) {
            self.send(&ToBoard::Panel(panel));
        }
        if self.next_beacon_ns.is_some_and(|due| now_ns >= due) {
            let beacon = m.beacon(now_ns);
            self.send(&beacon);
            let period = io_link::BEACON_PERIOD_US * 1000;
            self.next_beacon_ns = Some((now_ns / period + 1) * period);
        }
    }

    /// The link of the power board, which reads `power`'s battery and e-stop.
    pub fn with_power(mut self, power: Arc<Mutex<PowerPlant>>) -> Self {
        self.power = Some(power);
        self
    }

    fn send(&mut self, msg: &ToBoard) {
        let mut buf = [0u8; io_link::MAX_FRAME];
        let frame = io_link::encode(msg, &mut buf).expect("a ToBoard message fits MAX_FRAME");
        self.out.extend_from_slice(frame);
    }

    /// The power board's inputs due by `now_ns`: the e-stop's changes, then the battery.
    fn power_inputs(&mut self, now_ns: u64) {
        let Some(p) = self.power.clone() else { return };
        let mut p = lock(&p);
        for pressed in p.take_estop_changes(now_ns) {
            self.send(&ToBoard::Estop { pressed });
        }
        if self.next_battery_ns.is_some_and(|due| now_ns >= due) {
            let counts = p.battery_counts(now_ns);
            self.send(&ToBoard::BatteryAdc { counts });
            let period = io_link::BATTERY_PERIOD_US * 1000;
            self.next_battery_ns = Some((now_ns / period + 1) * period);
        }
    }

    /// The first push time after `now_ns`: `ENCODER_LEAD_US` before a whole period.
    fn push_after(now_ns: u64) -> u64 {
        let period = io_link::ENCODER_PERIOD_US * 1000;
        let lead = io_link::ENCODER_LEAD_US * 1000;
        (now_ns + lead) / period * period + period - lead
    }
}

impl Responder for LinkPeer {
    fn on_byte(&mut self, rx: RxChar, now_ns: u64) {
        match self.decoder.push(rx.byte) {
            Some(Ok(FromBoard::Hello { kind })) => {
                tracing::debug!(?kind, straps = ?self.straps, "board said hello: sending straps");
                self.hello.store(true, Ordering::Relaxed);
                if self.wfi {
                    self.send(&ToBoard::IdleWithWfi);
                }
                self.send(&ToBoard::Straps(self.straps));
                if self.chassis.is_some() {
                    self.next_push_ns = Some(Self::push_after(now_ns));
                }
                if let Some(p) = self.power.clone() {
                    // The button's level as it is, then the first reading at once.
                    let pressed = lock(&p).pressed();
                    self.send(&ToBoard::Estop { pressed });
                    self.next_battery_ns = Some(now_ns);
                    self.power_inputs(now_ns);
                }
                if let Some(m) = self.match_plant.clone() {
                    // The panel as it is, then the beacon at once.
                    let panel = lock(&m).panel_now(now_ns);
                    self.send(&ToBoard::Panel(panel));
                    self.next_beacon_ns = Some(now_ns);
                    self.match_inputs(now_ns);
                }
            }
            Some(Ok(FromBoard::Motors { left, right })) => match &self.chassis {
                Some(c) => lock(c).on_motors(left, right, now_ns / 1000),
                None => tracing::warn!(
                    "board {} drives motors, but the scenario has no chassis for it",
                    self.address
                ),
            },
            Some(Ok(FromBoard::Pwm { pulses })) => {
                let mut plant = self.plant.lock().unwrap_or_else(|e| e.into_inner());
                plant.on_pwm(self.address, &pulses, now_ns / 1000);
            }
            Some(Ok(FromBoard::Power {
                mosfet_on,
                low_battery,
            })) => match &self.power {
                Some(p) => lock(p).on_outputs(mosfet_on, low_battery, now_ns),
                None => tracing::warn!(
                    "board {} drives a power MOSFET, but the scenario has no [power] for it",
                    self.address
                ),
            },
            Some(Ok(FromBoard::Leds { bits })) => match &self.match_plant {
                Some(m) => lock(m).on_leds(bits, now_ns),
                None => tracing::debug!("board {} drives LEDs {bits:#04x}", self.address),
            },
            Some(Err(e)) => tracing::warn!("I/O link of board {}: {e}", self.address),
            None => {}
        }
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        if let (Some(due), Some(c)) = (self.next_push_ns, &self.chassis) {
            if now_ns >= due {
                let (left, right) = lock(c).encoders(now_ns / 1000);
                self.send(&ToBoard::Encoders { left, right });
                self.next_push_ns = Some(Self::push_after(now_ns));
            }
        }
        if self.hello.load(Ordering::Relaxed) {
            self.power_inputs(now_ns);
            self.match_inputs(now_ns);
        }
        out.append(&mut self.out);
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        if !self.out.is_empty() {
            return Some(0);
        }
        let estop = self
            .power
            .as_ref()
            .filter(|_| self.next_battery_ns.is_some())
            .and_then(|p| lock(p).next_estop_ns());
        let panel = self
            .match_plant
            .as_ref()
            .filter(|_| self.next_beacon_ns.is_some())
            .and_then(|m| lock(m).next_change_ns());
        [
            self.next_push_ns,
            self.next_battery_ns,
            estop,
            self.next_beacon_ns,
            panel,
        ]
        .into_iter()
        .flatten()
        .min()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::LinkPeer;

    #[test]
    fn encoders_are_pushed_250_us_before_each_millisecond() {
        assert_eq!(LinkPeer::push_after(0), 750_000);
        assert_eq!(LinkPeer::push_after(749_999), 750_000);
        assert_eq!(LinkPeer::push_after(750_000), 1_750_000);
        assert_eq!(LinkPeer::push_after(1_000_000), 1_750_000);
    }
}
