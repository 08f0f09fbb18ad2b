//! The power board: battery voltage, low-battery alarm, emergency stop and the 30 A MOSFET
//! that feeds the motors, as an RS485 bus slave at the fixed address `0x10`.
//!
//! ## Product rules (decisions)
//!
//! - **The MOSFET** is on when the IA wants it on and the emergency stop is released. The IA
//!   wants it on from boot ([`PowerConfig::power_on_at_boot`], default on: the boards are
//!   powered by the logic supply, the MOSFET only feeds the motors) until it sends
//!   `SetPower { on: false }`.
//! - **Emergency stop.** A press turns the MOSFET off at once: [`PowerBoard::on_estop`] returns
//!   the new outputs for the firmware to drive in the same interrupt. The stop **latches**:
//!   releasing the button does not turn the MOSFET back on; the IA must send
//!   `SetPower { on: true }` after the release. While the button is pressed, `SetPower { on:
//!   true }` is refused `Nack Busy` (and `SetPower { on: false }` is acknowledged).
//! - **Reports.** A `BatteryReport` (voltage, e-stop, MOSFET) is queued at the first battery
//!   reading (none before: the voltage is not known), then on every change of the
//!   e-stop, of the MOSFET or of the low-battery alarm, and every
//!   [`PowerConfig::report_period_us`] when nothing else is queued, so a board the IA polls
//!   every cycle sends one about ten times a second and a queue the IA stops emptying does
//!   not fill with stale periodic reports. Each is a snapshot taken when it was queued.
//! - **Battery.** The voltage is the latest ADC reading through the divider and calibration
//!   ([`BatteryConfig`], the one place where counts become millivolts); the low-battery alarm
//!   has hysteresis and drives the board's alarm output. Nothing else follows from it: cutting
//!   the motors on a low battery is the IA's decision (it reads the voltage in the reports).
//! - Any other order the IA may send a power board is answered `Nack NotSupported`; broadcasts
//!   are never answered.

use bus_protocol::{Ack, NodeKind};
use bus_protocol::{Address, BatteryReport, EstopState, Instruction, Message, Nack, NackCode};

use crate::slave::{answer_with, not_supported, BusOutput, Heard, ReportQueue, SlaveRx};
use crate::slave::{SlaveStats, ToMessage};

mod battery;

pub use battery::BatteryConfig;

/// Capacity of the power board's report queue.
pub const REPORT_QUEUE: usize = 8;

/// Static configuration of the power board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PowerConfig {
    /// The battery measurement and alarm.
    pub battery: BatteryConfig,
    /// Period of the unprompted `BatteryReport` (µs).
    pub report_period_us: u32,
    /// Whether the IA's wish starts as "on" (see the module's rules).
    pub power_on_at_boot: bool,
    /// Silence on the bus after which a partial frame is discarded (µs).
    pub bus_idle_timeout_us: u32,
}

impl PowerConfig {
    /// [`BatteryConfig::DEFAULT`], a report every 100 ms, power on at boot, the protocol's idle
    /// timeout.
    pub const DEFAULT: PowerConfig = PowerConfig {
        battery: BatteryConfig::DEFAULT,
        report_period_us: 100_000,
        power_on_at_boot: true,
        bus_idle_timeout_us: (bus_protocol::LineConfig::DEFAULT.idle_timeout_ns() / 1000) as u32,
    };
}

impl Default for PowerConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What the board drives: the firmware sets its pins to these after every call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PowerOutputs {
    /// The 30 A MOSFET's gate: motor power.
    pub mosfet_on: bool,
    /// The low-battery alarm (buzzer / LED).
    pub low_battery: bool,
}

/// A frame the power board queues for the IA.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerReport {
    /// A snapshot of the battery, the e-stop and the MOSFET.
    Battery(BatteryReport),
}

impl ToMessage for PowerReport {
    fn message(&self) -> Message {
        match *self {
            PowerReport::Battery(b) => Message::BatteryReport(b),
        }
    }
}

/// Counters, for logs and the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PowerStats {
    /// The bus slave's counters.
    pub bus: SlaveStats,
    /// Emergency-stop presses seen.
    pub estop_presses: u32,
    /// `SetPower { on: true }` refused because the e-stop was pressed.
    pub refused_power_on: u32,
}

/// The power board's behaviour.
#[derive(Debug, Clone)]
pub struct PowerBoard {
    config: PowerConfig,
    rx: SlaveRx,
    reports: ReportQueue<PowerReport, REPORT_QUEUE>,
    /// The IA's wish for the MOSFET (reset by an e-stop press: the stop latches).
    wanted_on: bool,
    estop: EstopState,
    /// The latest battery reading (mV), once there is one.
    voltage_mv: Option<u16>,
    low_battery: bool,
    next_report_us: u64,
    stats: PowerStats,
}

impl PowerBoard {
    /// The board at its fixed address, before any reading: voltage unknown, e-stop released.
    pub fn new(config: PowerConfig) -> Self {
        PowerBoard {
            config,
            rx: SlaveRx::new(Address::POWER, config.bus_idle_timeout_us),
            reports: ReportQueue::new(),
            wanted_on: config.power_on_at_boot,
            estop: EstopState::Released,
            voltage_mv: None,
            low_battery: false,
            next_report_us: 0,
            stats: PowerStats::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PowerConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> PowerStats {
        PowerStats {
            bus: self.rx.stats,
            ..self.stats
        }
    }

    /// What the board drives now.
    pub fn outputs(&self) -> PowerOutputs {
        PowerOutputs {
            mosfet_on: self.wanted_on && self.estop == EstopState::Released,
            low_battery: self.low_battery,
        }
    }

    /// The latest battery voltage (mV), once the battery was read.
    pub fn voltage_mv(&self) -> Option<u16> {
        self.voltage_mv
    }

    /// The e-stop as last read.
    pub fn estop(&self) -> EstopState {
        self.estop
    }

    /// Number of reports waiting for a `Poll`.
    pub fn queued_reports(&self) -> usize {
        self.reports.len()
    }

    /// The emergency-stop input changed (or was read): `pressed` at `now_us`. Returns the
    /// outputs to drive at once.
    pub fn on_estop(&mut self, pressed: bool, _now_us: u64) -> PowerOutputs {
        let state = if pressed {
            EstopState::Pressed
        } else {
            EstopState::Released
        };
        if state != self.estop {
            self.estop = state;
            if pressed {
                self.wanted_on = false;
                self.stats.estop_presses = self.stats.estop_presses.wrapping_add(1);
            }
            self.report();
        }
        self.outputs()
    }

    /// A battery ADC reading (`counts`) at `now_us`.
    pub fn on_battery_adc(&mut self, counts: u16, _now_us: u64) -> PowerOutputs {
        let mv = self.config.battery.millivolts(counts);
        let first = self.voltage_mv.replace(mv).is_none();
        let low = self.config.battery.low_alarm(self.low_battery, mv);
        if low != self.low_battery || first {
            self.low_battery = low;
            self.report();
        }
        self.outputs()
    }

    /// Periodic work (every ~1 ms): the bus idle check and the periodic report.
    pub fn tick(&mut self, now_us: u64) -> BusOutput {
        if now_us >= self.next_report_us {
            self.next_report_us = now_us + u64::from(self.config.report_period_us);
            if self.reports.is_empty() {
                self.report();
            }
        }
        let first = self.rx.idle_check(now_us);
        self.act(first)
    }

    /// Feeds one byte received on the RS485 bus at `now_us`. Returns the answer to send at
    /// once, if this byte completed a question to this board.
    pub fn on_bus_byte(&mut self, byte: u8, now_us: u64) -> BusOutput {
        let first = self.rx.byte(byte, now_us);
        self.act(first)
    }

    fn act(&mut self, first: Option<Heard>) -> BusOutput {
        let mut out = BusOutput::default();
        let mut heard = first;
        while let Some(h) = heard {
            self.on_frame(h, &mut out);
            heard = self.rx.next_heard();
        }
        out
    }

    fn on_frame(&mut self, heard: Heard, out: &mut BusOutput) {
        let Heard { frame, unicast } = heard;
        if !unicast {
            // MatchStart, MatchEnd, broadcast Stop: nothing for the power board to do.
            return;
        }
        out.question_end = true;
        let me = self.rx.address();
        let reply = match &frame.message {
            Message::Poll(p) => {
                out.answer = Some(self.reports.poll_answer(me, p.budget, &mut self.rx.stats));
                return;
            }
            Message::SetPower(p) => Some(self.set_power(p.on)),
            other => not_supported(other, NodeKind::Power),
        };
        if let Some(msg) = reply {
            out.answer = answer_with(&mut self.rx.stats, me, &msg);
        }
    }

    fn set_power(&mut self, on: bool) -> Message {
        let instruction = Instruction::SetPower.code();
        if on && self.estop == EstopState::Pressed {
            self.stats.refused_power_on = self.stats.refused_power_on.wrapping_add(1);
            return Nack {
                instruction,
                error: NackCode::Busy,
            }
            .into();
        }
        if on != self.wanted_on {
            self.wanted_on = on;
            self.report();
        }
        Ack { instruction }.into()
    }

    /// Queues a snapshot of the state; none before the battery was first read (a report
    /// would give 0 mV).
    fn report(&mut self) {
        let Some(voltage_mv) = self.voltage_mv else {
            return;
        };
        let snapshot = BatteryReport {
            voltage_mv,
            estop: self.estop,
            power_on: self.outputs().mosfet_on,
        };
        self.reports
            .push(PowerReport::Battery(snapshot), &mut self.rx.stats);
    }
}

#[cfg(test)]
mod tests;
