//! The plant around the boards: hobby servos driven by the boards' PWM outputs (over the I/O
//! link) and AX-12 servos on each board's AX-12 bus (its aux UART). The models are the
//! `emulators` crate's; this module only wires them to the boards' lines and samples them.
//! Everything runs on the run's virtual clock (µs here, as the models count).
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use bus_hub::{Responder, RxChar};
use emulators::ax12::{Ax12, Ax12Bus};
use emulators::pwm_servo::PwmServo;

use crate::spec::{ServoKind, ServoSpec};

/// The PWM models settle on their initial pulse before run time 0; their clock runs this
/// much ahead of run time.
const SETTLE_US: u64 = 1_000_000;

/// All servo models of a run.
pub struct Plant {
    pwm: BTreeMap<u8, PwmServo>,
    /// AX-12 servos not on a served bus, by global id (they keep their initial position).
    ax12_pending: BTreeMap<u8, u16>,
    /// Each board's AX-12 bus, by board address.
    ax12_buses: Vec<(u8, Arc<Mutex<Ax12Bus>>)>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Plant {
    /// The servos of `spec`, at their initial positions.
    pub fn new(spec: &[ServoSpec]) -> Plant {
        let mut pwm = BTreeMap::new();
        let mut ax12_pending = BTreeMap::new();
        for servo in spec {
            match servo.kind {
                ServoKind::Pwm => {
                    let mut model = PwmServo::default();
                    // The servo holds its initial position, as if its last pulse were that.
                    model.set_pulse(servo.initial, 0);
                    model.step(SETTLE_US);
                    pwm.insert(servo.id, model);
                }
                ServoKind::Ax12 => {
                    ax12_pending.insert(servo.id, servo.initial);
                }
            }
        }
        Plant {
            pwm,
            ax12_pending,
            ax12_buses: Vec::new(),
        }
    }

    /// Board `address` set its PWM outputs at `now_us`.
    pub fn on_pwm(&mut self, address: u8, pulses: &[u16], now_us: u64) {
        for (channel, &pulse) in pulses.iter().enumerate() {
            let id = address * 10 + channel as u8;
            if let Some(servo) = self.pwm.get_mut(&id) {
                servo.set_pulse(pulse, now_us + SETTLE_US);
            }
        }
    }

    /// Every servo's position in its destination units at `now_us`, by global id, after
    /// stepping the models to `now_us`.
    pub fn positions(&mut self, now_us: u64) -> Vec<(u8, u16)> {
        let mut out: Vec<(u8, u16)> = self
            .pwm
            .iter_mut()
            .map(|(&id, s)| {
                s.step(now_us + SETTLE_US);
                (id, s.position_as_pulse_tenth_us())
            })
            .collect();
        out.extend(self.ax12_pending.iter().map(|(&id, &p)| (id, p)));
        for (address, bus) in &self.ax12_buses {
            let mut bus = lock(bus);
            bus.step(now_us);
            out.extend(
                bus.servos()
                    .map(|s| (address * 10 + s.id, s.present_position)),
            );
        }
        out.sort_unstable();
        out
    }

    /// Board `address`'s AX-12 bus, as the other node of that board's AX-12 line.
    pub fn ax12_bus(&mut self, address: u8) -> Ax12Line {
        let mut bus = Ax12Bus::new();
        let mine: Vec<(u8, u16)> = self
            .ax12_pending
            .iter()
            .filter(|(&id, _)| id / 10 == address)
            .map(|(&id, &p)| (id, p))
            .collect();
        for &(id, position) in &mine {
            self.ax12_pending.remove(&id);
            bus.add(Ax12::with_position(id % 10, position));
        }
        let bus = Arc::new(Mutex::new(bus));
        self.ax12_buses.push((address, bus.clone()));
        Ax12Line { bus }
    }
}

/// A board's AX-12 servos as a node of its AX-12 line (a [`Responder`] for a hub).
pub struct Ax12Line {
    bus: Arc<Mutex<Ax12Bus>>,
}

impl Ax12Line {
    /// The soonest any servo of this bus can answer an instruction that starts now, with a
    /// line of `char_ns` per character: a whole packet (at least 6 characters) plus its
    /// return delay; `u64::MAX` when no servo answers (none there, or status return level 0).
    pub fn lookahead(&self, char_ns: u64) -> impl Fn() -> u64 {
        let bus = self.bus.clone();
        move || {
            let bus = lock(&bus);
            let ids: Vec<u8> = bus.servos().map(|s| s.id).collect();
            ids.iter()
                .filter_map(|&id| bus.servo(id))
                .map(|s| 6 * char_ns + s.return_delay_us() * 1000)
                .min()
                .unwrap_or(u64::MAX)
        }
    }
}

impl Responder for Ax12Line {
    fn on_byte(&mut self, rx: RxChar, now_ns: u64) {
        lock(&self.bus).on_bytes(&[rx.byte], now_ns / 1000);
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        let mut bus = lock(&self.bus);
        bus.step(now_ns / 1000);
        out.extend(bus.poll(now_ns / 1000));
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        lock(&self.bus).next_reply_due().map(|us| us * 1000)
    }
}
