//! The plant around the boards: hobby servos driven by the boards' PWM outputs (over the I/O
//! link) and AX-12 servos on each board's AX-12 bus (its aux UART). The models are the
//! `emulators` crate's; this module only wires them to the QEMU boards and samples them.
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use bus_hub::{Clock, PacedClock};

use emulators::ax12::{Ax12, Ax12Bus};
use emulators::pwm_servo::PwmServo;

use crate::spec::{ServoKind, ServoSpec};

/// The PWM models settle on their initial pulse before run time 0; their clock runs this
/// much ahead of run time.
const SETTLE_US: u64 = 1_000_000;

/// All servo models of a run.
pub struct Plant {
    pwm: BTreeMap<u8, PwmServo>,
    /// AX-12 servos not yet handed to their bus thread, by global id.
    ax12_pending: BTreeMap<u8, u16>,
    /// Each board's AX-12 bus, by board address: its thread serves the UART, the sampler
    /// steps the servos' motion to the sampling time.
    ax12_buses: Vec<(u8, Arc<Mutex<Ax12Bus>>)>,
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

    /// Board `address` set its PWM outputs.
    pub fn on_pwm(&mut self, address: u8, pulses: &[u16], now_us: u64) {
        for (channel, &pulse) in pulses.iter().enumerate() {
            let id = address * 10 + channel as u8;
            if let Some(servo) = self.pwm.get_mut(&id) {
                servo.set_pulse(pulse, now_us + SETTLE_US);
            }
        }
    }

    /// Advances the PWM servo models to `now_us`.
    pub fn step(&mut self, now_us: u64) {
        for servo in self.pwm.values_mut() {
            servo.step(now_us + SETTLE_US);
        }
    }

    /// Every servo's position in its destination units at `now_us`, by global id (AX-12s not
    /// on a served bus keep their initial position).
    pub fn positions(&self, now_us: u64) -> Vec<(u8, u16)> {
        let mut out: Vec<(u8, u16)> = self
            .pwm
            .iter()
            .map(|(&id, s)| (id, s.position_as_pulse_tenth_us()))
            .collect();
        out.extend(self.ax12_pending.iter().map(|(&id, &p)| (id, p)));
        for (address, bus) in &self.ax12_buses {
            let mut bus = bus.lock().unwrap_or_else(|e| e.into_inner());
            bus.step(now_us);
            out.extend(
                bus.servos()
                    .map(|s| (address * 10 + s.id, s.present_position)),
            );
        }
        out.sort_unstable();
        out
    }

    /// Serves board `address`'s AX-12 bus (its aux UART socket) in a thread until `stop`, on
    /// the world clock.
    pub fn spawn_ax12_bus(
        &mut self,
        address: u8,
        mut stream: UnixStream,
        clock: PacedClock,
        stop: Arc<AtomicBool>,
    ) -> JoinHandle<()> {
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
        std::thread::Builder::new()
            .name(format!("ax12-bus-{address}"))
            .spawn(move || {
                let mut buf = [0u8; 256];
                while !stop.load(Ordering::Relaxed) {
                    // Sleep until the next answer is due, or at most 20 ms (to see `stop`).
                    let now_us = clock.now_ns() / 1000;
                    let due = bus
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .next_reply_due();
                    let wait_us =
                        due.map_or(20_000, |d| d.saturating_sub(now_us).clamp(20, 20_000));
                    let _ = stream.set_read_timeout(Some(Duration::from_micros(wait_us)));
                    let read = stream.read(&mut buf);
                    let now_us = clock.now_ns() / 1000;
                    let mut bus = bus.lock().unwrap_or_else(|e| e.into_inner());
                    match read {
                        Ok(0) => break,
                        Ok(n) => bus.on_bytes(&buf[..n], now_us),
                        Err(e)
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                            ) => {}
                        Err(_) => break,
                    }
                    bus.step(now_us);
                    let reply = bus.poll(now_us);
                    drop(bus);
                    if !reply.is_empty() && stream.write_all(&reply).is_err() {
                        break;
                    }
                }
            })
            .expect("spawn the AX-12 bus thread")
    }
}
