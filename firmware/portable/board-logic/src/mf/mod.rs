//! The multi-function (MF) board: RS485 bus slave, PWM servo interpolation and the AX-12
//! sequencer. See the [crate documentation](crate) for the product rules this implements.
//!
//! Split by concern: [`MfBoard`] and its public types here; the bus slave (decode, filter,
//! answer, orders) in `bus`, the PWM ramps in `pwm`, the AX-12 sequencer in `ax12`.

use core::fmt;

use bus_protocol::{Address, Message, MotionStatus, Nack, PoseReport, ServoStatus};
use dynamixel::StatusDecoder;

pub use crate::slave::{Answer, BusOutput};
use crate::slave::{ReportQueue, SlaveRx, SlaveStats, ToMessage};

mod ax12;
mod bus;
mod motion;
mod pwm;

pub use self::motion::{
    configured, duty_units, pose_report, wire_state, MotionPart, POSE_REPORT_INTERVAL_US,
    THETA_MAX_MRAD,
};

use ax12::{Ax12Slot, SlotState, Txn};
use pwm::PwmChannel;

/// Number of PWM servo outputs (local IDs `0..=5`).
pub const PWM_CHANNELS: usize = 6;
/// Number of AX-12 servos (local IDs = Dynamixel IDs `6..=9`).
pub const AX12_SERVOS: usize = 4;
/// Local ID (and Dynamixel ID) of the first AX-12.
pub const AX12_FIRST_ID: u8 = 6;
/// Capacity of the report queue emptied by `Poll`.
pub const REPORT_QUEUE: usize = 16;
/// Highest AX-12 goal position / torque limit accepted in a `MoveServos` entry.
pub const AX12_VALUE_MAX: u16 = 1023;
/// The six PWM servo outputs.
pub trait ServoPwm {
    /// Sets output `channel` (`0..=5`) to a pulse width in units of 0.1 µs (`12546` =
    /// 1254.6 µs); `0` turns the output off.
    fn set_pulse(&mut self, channel: u8, pulse_tenth_us: u16);
}

/// The half-duplex Dynamixel (AX-12) bus.
///
/// `recv` must only return bytes sent by the servos: if the hardware echoes the board's own
/// transmission (shared TX/RX line), the implementation discards the echo.
pub trait Ax12Port {
    /// Sends a whole packet (the implementation handles the direction switch).
    fn send(&mut self, bytes: &[u8]);
    /// Returns the next received byte, without blocking.
    fn recv(&mut self) -> Option<u8>;
}

/// Static configuration of an MF board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MfConfig {
    /// Bit `n` set = local servo `n` is fitted (`0..=5` PWM outputs, `6..=9` AX-12 with that
    /// Dynamixel ID; the kind follows from the local ID). Moves of unfitted servos are refused.
    pub fitted: u16,
    /// Pulse (0.1 µs) each PWM servo is assumed to be at before its first move: the first
    /// move interpolates from it. Outputs stay off (pulse 0) until their first move.
    pub pwm_start_pulse: [u16; PWM_CHANNELS],
    /// Lowest accepted PWM destination (0.1 µs).
    pub pwm_min: u16,
    /// Highest accepted PWM destination (0.1 µs).
    pub pwm_max: u16,
    /// How long to wait for an AX-12 status packet after sending an instruction (µs).
    pub ax12_status_timeout_us: u32,
    /// How many times an AX-12 transaction is retried after a timeout or a corrupted status
    /// before the failure is reported.
    pub ax12_retries: u8,
    /// Silence on the bus after which a partial frame is discarded (µs), checked by
    /// [`MfBoard::check_bus_idle`]. The protocol's value is 4 characters (40 µs at 1 Mbaud);
    /// an emulated bus, whose bytes reach the board subject to host scheduling, needs more.
    pub bus_idle_timeout_us: u32,
    /// Period of the PWM output updates during a ramp (µs): a hobby servo samples its pulse
    /// once per frame (20 ms), so updating more often changes nothing at the servo.
    pub pwm_update_us: u32,
}

impl MfConfig {
    /// Every servo fitted, PWM 500..=2500 µs starting at 1500 µs, AX-12 timeout 3 ms, 2
    /// retries, the protocol's idle timeout, PWM updated every 20 ms.
    pub const DEFAULT: MfConfig = MfConfig {
        fitted: 0x03FF,
        pwm_start_pulse: [15_000; PWM_CHANNELS],
        pwm_min: 5_000,
        pwm_max: 25_000,
        ax12_status_timeout_us: 3_000,
        ax12_retries: 2,
        bus_idle_timeout_us: (bus_protocol::LineConfig::DEFAULT.idle_timeout_ns() / 1000) as u32,
        pwm_update_us: 20_000,
    };

    /// The default configuration with exactly the local servos of `locals` fitted (IDs above
    /// 9 are ignored).
    pub const fn with_servos(locals: &[u8]) -> MfConfig {
        let mut fitted = 0u16;
        let mut i = 0;
        while i < locals.len() {
            if locals[i] <= 9 {
                fitted |= 1 << locals[i];
            }
            i += 1;
        }
        MfConfig {
            fitted,
            ..Self::DEFAULT
        }
    }

    /// `true` if local servo `local` (`0..=9`) is fitted.
    pub const fn is_fitted(&self, local: u8) -> bool {
        local <= 9 && self.fitted & (1 << local) != 0
    }
}

impl Default for MfConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Counters, for logs and the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MfStats {
    /// The bus slave's counters (frames, polls, answers, dropped reports).
    pub bus: SlaveStats,
    /// `MoveServos` messages that concerned at least one servo of this board.
    pub moves: u32,
    /// AX-12 instruction packets sent (retries included).
    pub ax12_sent: u32,
    /// AX-12 retries.
    pub ax12_retries: u32,
    /// AX-12 transactions that failed after the last retry (each one queued a report).
    pub ax12_failures: u32,
    /// Bytes received on the AX-12 bus while no answer was expected.
    pub ax12_stray_bytes: u32,
}

/// A frame queued for the IA, sent at the next `Poll`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Report {
    /// An AX-12 failed (or recovered: `fault == ServoFault::Ok`).
    Servo(ServoStatus),
    /// A broadcast order was partly refused (e.g. `MoveServos` naming a servo this board does
    /// not have, or a destination out of range).
    Nack(Nack),
    /// The motion state changed.
    Motion(MotionStatus),
    /// The odometry pose (periodic while moving, and on arrival or blocking).
    Pose(PoseReport),
}

impl ToMessage for Report {
    fn message(&self) -> Message {
        match *self {
            Report::Servo(s) => Message::ServoStatus(s),
            Report::Nack(n) => Message::Nack(n),
            Report::Motion(m) => Message::MotionStatus(m),
            Report::Pose(p) => Message::PoseReport(p),
        }
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&ToMessage::message(self), f)
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Report {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// The multi-function board's servo and bus behaviour.
#[derive(Debug, Clone)]
pub struct MfBoard {
    config: MfConfig,
    rx: SlaveRx,
    reports: ReportQueue<Report, REPORT_QUEUE>,
    pwm: [PwmChannel; PWM_CHANNELS],
    ax12: [Ax12Slot; AX12_SERVOS],
    txn: Option<Txn>,
    status: StatusDecoder,
    /// The MF's own counters (`bus` is the receiver's, filled in by [`MfBoard::stats`]).
    stats: MfStats,
    /// Motion control and its reports.
    motion: MotionPart,
}

impl MfBoard {
    /// A board at bus address `address` (its address switches, `1..=15`). With any other
    /// address no servo ever matches, and it still answers `Poll`s addressed to it.
    pub fn new(address: Address, config: MfConfig) -> Self {
        // `Config::DEFAULT` is valid (checked by motion's and this crate's tests).
        match Self::with_motion(address, config, ::motion::Config::DEFAULT) {
            Ok(board) => board,
            Err(e) => panic!("{e}"),
        }
    }

    /// A board as [`new`](Self::new) with the motion controller configured by `motion`,
    /// refused (naming the field) if it makes no sense.
    pub fn with_motion(
        address: Address,
        config: MfConfig,
        motion: ::motion::Config,
    ) -> Result<Self, ::motion::ConfigError> {
        let motion = MotionPart::new(motion)?;
        let mut pwm = [PwmChannel::new(0); PWM_CHANNELS];
        for (ch, start) in pwm.iter_mut().zip(config.pwm_start_pulse) {
            *ch = PwmChannel::new(start);
        }
        Ok(MfBoard {
            config,
            rx: SlaveRx::new(address, config.bus_idle_timeout_us),
            reports: ReportQueue::new(),
            pwm,
            ax12: [Ax12Slot::new(); AX12_SERVOS],
            txn: None,
            status: StatusDecoder::new(),
            stats: MfStats::default(),
            motion,
        })
    }

    /// This board's bus address.
    pub fn address(&self) -> Address {
        self.rx.address()
    }

    /// The configuration.
    pub fn config(&self) -> &MfConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> MfStats {
        MfStats {
            bus: self.rx.stats,
            ..self.stats
        }
    }

    /// Number of reports waiting for a `Poll`.
    pub fn queued_reports(&self) -> usize {
        self.reports.len()
    }

    /// Last pulse given to PWM output `channel` (0 = off or no such channel).
    pub fn pwm_output(&self, channel: u8) -> u16 {
        self.pwm.get(channel as usize).map_or(0, |c| c.output)
    }

    /// `true` when no AX-12 transaction is in flight or pending and every PWM ramp reached its
    /// destination at `now_us` (after the last `poll`).
    pub fn is_idle(&self, now_us: u64) -> bool {
        self.txn.is_none()
            && self.ax12.iter().all(|s| s.state == SlotState::Idle)
            && self
                .pwm
                .iter()
                .all(|c| !c.driven || (now_us >= c.t1_us && c.output == c.to))
    }
    /// Periodic work (every ~1 ms): updates the PWM ramps and runs the AX-12 sequencer.
    /// Never blocks: it only handles what the port has already received.
    pub fn poll(&mut self, now_us: u64, pwm: &mut impl ServoPwm, ax12: &mut impl Ax12Port) {
        self.run_pwm(now_us, pwm);
        self.run_ax12(now_us, ax12);
    }
}
