//! The power board's surroundings in the run: the battery pack (open-circuit voltage and
//! internal resistance, sagging under the motors' current), the emergency-stop button on its
//! schedule, and the MOSFET that feeds the motors, as the board drives it. Played over the power
//! board's I/O link (`run/link.rs`), on the run's virtual clock.
//!
//! What the rig records here is what a logic analyser on the board's pins would see: when the
//! e-stop input changed (the rig drove it), when the MOSFET gate changed (the board's `Power`
//! frame reached the rig). Under QEMU both travel as I/O-link frames, so a measured e-stop →
//! MOSFET time includes those two frames' transfer (4 bytes each, 40 µs each at the link's
//! 1 Mbaud): an upper bound on the pin-to-pin time.
use std::sync::{Arc, Mutex};

use crate::chassis_plant::ChassisPlant;
use crate::power_spec::PowerSpec;

/// What the power plant recorded, for the judges and the report. Times are ns of run time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PowerRecord {
    /// When the e-stop input changed: (time, pressed).
    pub estop: Vec<(u64, bool)>,
    /// When the MOSFET gate changed: (time, on).
    pub mosfet: Vec<(u64, bool)>,
    /// When the low-battery alarm changed: (time, on).
    pub low_battery: Vec<(u64, bool)>,
    /// The pack's voltage at each ADC push: (time, mV).
    pub pack_mv: Vec<(u64, f64)>,
}

/// The plant around the power board.
pub struct PowerPlant {
    spec: PowerSpec,
    t0_ns: Option<u64>,
    /// The next e-stop change of the schedule to play.
    next_change: usize,
    mosfet_on: bool,
    /// The chassis whose motors the MOSFET feeds, if the scenario has one.
    chassis: Option<Arc<Mutex<ChassisPlant>>>,
    /// What happened.
    pub record: PowerRecord,
}

impl PowerPlant {
    /// The plant of `spec`; the MOSFET off until the board says otherwise.
    pub fn new(spec: PowerSpec, chassis: Option<Arc<Mutex<ChassisPlant>>>) -> PowerPlant {
        let plant = PowerPlant {
            spec,
            t0_ns: None,
            next_change: 0,
            mosfet_on: false,
            chassis,
            record: PowerRecord::default(),
        };
        plant.feed_motors(0);
        plant
    }

    /// The scenario's time zero (the e-stop schedule counts from it).
    pub fn set_t0(&mut self, t0_ns: u64) {
        self.t0_ns.get_or_insert(t0_ns);
    }

    /// When the next e-stop change is due (ns of run time), once time zero is known.
    pub fn next_estop_ns(&self) -> Option<u64> {
        let change = self.spec.estop.get(self.next_change)?;
        Some(self.t0_ns? + change.at_ms * 1_000_000)
    }

    /// The e-stop changes due by `now_ns`, in order (each recorded as happening now).
    pub fn take_estop_changes(&mut self, now_ns: u64) -> Vec<bool> {
        let mut out = Vec::new();
        while self.next_estop_ns().is_some_and(|t| t <= now_ns) {
            let pressed = self.spec.estop[self.next_change].pressed;
            self.next_change += 1;
            self.record.estop.push((now_ns, pressed));
            out.push(pressed);
        }
        out
    }

    /// Whether the button is pressed now (before any change: released).
    pub fn pressed(&self) -> bool {
        self.record.estop.last().is_some_and(|&(_, p)| p)
    }

    /// The ADC reading of the pack's voltage at `now_ns` (the sag under the motors' current
    /// as the chassis draws it now); also passes that voltage to the motors.
    pub fn battery_counts(&mut self, now_ns: u64) -> u16 {
        let amps = self.motor_amps(now_ns);
        let mv = self.spec.terminal_mv(amps);
        self.record.pack_mv.push((now_ns, mv));
        self.feed_motors(now_ns);
        self.spec.adc_counts(mv)
    }

    /// The board drove its outputs at `now_ns`.
    pub fn on_outputs(&mut self, mosfet_on: bool, low_battery: bool, now_ns: u64) {
        if self.record.mosfet.last().map(|&(_, on)| on) != Some(mosfet_on) {
            self.record.mosfet.push((now_ns, mosfet_on));
        }
        if self
            .record
            .low_battery
            .last()
            .map_or(low_battery, |&(_, on)| on != low_battery)
        {
            self.record.low_battery.push((now_ns, low_battery));
        }
        self.mosfet_on = mosfet_on;
        self.feed_motors(now_ns);
    }

    /// The current the motors draw from the pack (A): each H-bridge draws its motor's current
    /// times its duty (none while the MOSFET is open).
    fn motor_amps(&self, now_ns: u64) -> f64 {
        let Some(c) = self.chassis.as_ref().filter(|_| self.mosfet_on) else {
            // An open MOSFET: the pack feeds nothing.
            return 0.0;
        };
        let mut c = c.lock().unwrap_or_else(|e| e.into_inner());
        c.step(now_ns / 1000);
        c.supply_current_a()
    }

    /// Gives the motors the pack's voltage when the MOSFET conducts, none when it is open.
    fn feed_motors(&self, now_ns: u64) {
        let Some(c) = &self.chassis else { return };
        let volts = if self.mosfet_on {
            self.record
                .pack_mv
                .last()
                .map_or(f64::from(self.spec.battery_mv), |&(_, mv)| mv)
                / 1000.0
        } else {
            0.0
        };
        c.lock()
            .unwrap_or_else(|e| e.into_inner())
            .set_supply_v(volts, now_ns / 1000);
    }
}
