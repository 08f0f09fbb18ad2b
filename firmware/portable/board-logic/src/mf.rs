//! The multi-function (MF) board: RS485 bus slave, PWM servo interpolation and the AX-12
//! sequencer. See the [crate documentation](crate) for the product rules this implements.

use core::fmt;

use bus_protocol::{
    Ack, Address, DecodeError, Decoder, Frame, GlobalServoId, Instruction, LocalServo, Message,
    MoveServos, Nack, NackCode, NodeKind, NothingToSend, ServoFault, ServoStatus, MAX_FRAME,
};
use dynamixel::{addr, ErrorFlags, InstructionPacket, StatusDecoder, StatusPacket};
use heapless::{Deque, Vec};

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
/// Size of an encoded `NothingToSend` frame (header + CRC, no payload).
const NOTHING_TO_SEND_LEN: usize = bus_protocol::OVERHEAD;
/// Largest AX-12 instruction packet this board sends (WRITE of 6 data bytes = 13 bytes).
const AX12_PACKET_MAX: usize = 16;
/// Upper bound of AX-12 state-machine steps per `poll` (each step completes, retries or
/// starts one transaction), so `poll` always returns quickly even with a misbehaving port.
const AX12_STEPS_PER_POLL: usize = 64;
/// Upper bound of bytes drained from the AX-12 port per step.
const AX12_BYTES_PER_STEP: usize = 2 * dynamixel::MAX_PACKET;

/// Answer bytes to put on the bus at once (one or more whole frames, at most [`MAX_FRAME`]).
pub type Answer = Vec<u8, MAX_FRAME>;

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
    /// Valid frames heard on the bus (any destination).
    pub frames_ok: u32,
    /// Valid frames addressed to this board or broadcast, and sent by the IA.
    pub frames_for_me: u32,
    /// Valid frames ignored: for another board, or not sent by the IA.
    pub frames_ignored: u32,
    /// Discarded frames: bad CRC.
    pub bad_crc: u32,
    /// Discarded frames: truncated (idle line or a new sync inside).
    pub truncated: u32,
    /// Discarded frames: length byte too large.
    pub too_long: u32,
    /// Discarded frames: unsupported protocol version.
    pub unsupported_version: u32,
    /// Discarded frames: invalid source or destination address.
    pub invalid_address: u32,
    /// Discarded frames: unknown instruction.
    pub unknown_instruction: u32,
    /// Discarded frames: malformed payload.
    pub malformed: u32,
    /// Polls answered.
    pub polls_answered: u32,
    /// Unicast orders answered with `Ack` or `Nack`.
    pub orders_answered: u32,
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
    /// Reports lost because the queue was full.
    pub reports_dropped: u32,
}

impl MfStats {
    /// Total discarded (broken) frames.
    pub fn frames_bad(&self) -> u32 {
        self.bad_crc
            + self.truncated
            + self.too_long
            + self.unsupported_version
            + self.invalid_address
            + self.unknown_instruction
            + self.malformed
    }
}

/// A frame queued for the IA, sent at the next `Poll`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Report {
    /// An AX-12 failed (or recovered: `fault == ServoFault::Ok`).
    Servo(ServoStatus),
    /// A broadcast order was partly refused (e.g. `MoveServos` naming a servo this board does
    /// not have, or a destination out of range).
    Nack(Nack),
}

impl Report {
    /// The message sent to the IA.
    pub fn message(&self) -> Message {
        match *self {
            Report::Servo(s) => Message::ServoStatus(s),
            Report::Nack(n) => Message::Nack(n),
        }
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.message(), f)
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Report {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// What the bus RX path returns for every byte (or idle event).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BusOutput {
    /// Bytes to transmit now (the answer to a question addressed to this board).
    pub answer: Option<Answer>,
    /// `true` when a valid frame addressed to this board itself (not broadcast) and sent by
    /// the IA ended with this byte: the firmware logs its `rx_end` timestamp here, and its
    /// `tx_start` when it starts sending `answer`.
    pub question_end: bool,
}

#[cfg(feature = "defmt")]
impl defmt::Format for BusOutput {
    fn format(&self, f: defmt::Formatter) {
        match &self.answer {
            Some(a) => defmt::write!(
                f,
                "BusOutput {{ answer: {=[u8]:02x}, question_end: {=bool} }}",
                a.as_slice(),
                self.question_end
            ),
            None => defmt::write!(
                f,
                "BusOutput {{ answer: None, question_end: {=bool} }}",
                self.question_end
            ),
        }
    }
}

/// One linear pulse ramp of a PWM output.
#[derive(Debug, Clone, Copy)]
struct PwmChannel {
    from: u16,
    to: u16,
    t0_us: u64,
    t1_us: u64,
    /// The output has been moved at least once (it is off until then).
    driven: bool,
    /// Last value given to `set_pulse` (0 = off / never set).
    output: u16,
    /// When `set_pulse` was last called (µs).
    output_at_us: u64,
}

impl PwmChannel {
    const fn new(start: u16) -> Self {
        PwmChannel {
            from: start,
            to: start,
            t0_us: 0,
            t1_us: 0,
            driven: false,
            output: 0,
            output_at_us: 0,
        }
    }

    /// Interpolated pulse at `now_us`.
    fn at(&self, now_us: u64) -> u16 {
        if now_us >= self.t1_us {
            return self.to;
        }
        if now_us <= self.t0_us {
            return self.from;
        }
        let span = (self.t1_us - self.t0_us) as i64;
        let done = (now_us - self.t0_us) as i64;
        let delta = self.to as i64 - self.from as i64;
        let p = self.from as i64 + delta * done / span;
        p.clamp(0, u16::MAX as i64) as u16
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SlotState {
    Idle,
    NeedRead,
    NeedWrite,
}

/// Pending work of one AX-12.
#[derive(Debug, Clone, Copy)]
struct Ax12Slot {
    state: SlotState,
    goal: u16,
    /// 0 = leave the torque limit unchanged.
    torque: u16,
    deadline_us: u64,
    present: Option<u16>,
    /// Bumped by every new move order of this servo.
    generation: u32,
    /// A failure was reported and no success since (a recovery report is due).
    faulty: bool,
}

impl Ax12Slot {
    const fn new() -> Self {
        Ax12Slot {
            state: SlotState::Idle,
            goal: 0,
            torque: 0,
            deadline_us: 0,
            present: None,
            generation: 0,
            faulty: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TxnKind {
    Read,
    Write,
}

/// The AX-12 transaction in flight.
#[derive(Debug, Clone)]
struct Txn {
    slot: usize,
    kind: TxnKind,
    generation: u32,
    attempt: u8,
    sent_at_us: u64,
    got_bytes: bool,
    packet: Vec<u8, AX12_PACKET_MAX>,
}

/// Why an AX-12 transaction failed.
#[derive(Debug, Clone, Copy)]
struct Failure {
    fault: ServoFault,
    device_error: u8,
    retryable: bool,
}

impl Failure {
    const fn retry(fault: ServoFault, device_error: u8) -> Self {
        Failure {
            fault,
            device_error,
            retryable: true,
        }
    }
}

/// The multi-function board's servo and bus behaviour.
#[derive(Debug, Clone)]
pub struct MfBoard {
    address: Address,
    config: MfConfig,
    decoder: Decoder,
    reports: Deque<Report, REPORT_QUEUE>,
    pwm: [PwmChannel; PWM_CHANNELS],
    ax12: [Ax12Slot; AX12_SERVOS],
    txn: Option<Txn>,
    status: StatusDecoder,
    stats: MfStats,
    /// When the last bus byte arrived (µs).
    last_rx_us: u64,
    /// The idle check ran since the last bus byte.
    line_quiet: bool,
}

impl MfBoard {
    /// A board at bus address `address` (its address switches, `1..=15`). With any other
    /// address no servo ever matches, and it still answers `Poll`s addressed to it.
    pub fn new(address: Address, config: MfConfig) -> Self {
        let mut pwm = [PwmChannel::new(0); PWM_CHANNELS];
        for (ch, start) in pwm.iter_mut().zip(config.pwm_start_pulse) {
            *ch = PwmChannel::new(start);
        }
        MfBoard {
            address,
            config,
            decoder: Decoder::new(),
            reports: Deque::new(),
            pwm,
            ax12: [Ax12Slot::new(); AX12_SERVOS],
            txn: None,
            status: StatusDecoder::new(),
            stats: MfStats::default(),
            last_rx_us: 0,
            line_quiet: true,
        }
    }

    /// This board's bus address.
    pub fn address(&self) -> Address {
        self.address
    }

    /// The configuration.
    pub fn config(&self) -> &MfConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> MfStats {
        self.stats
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

    // -----------------------------------------------------------------------------------------
    // Bus (RX interrupt) path: decode, filter, answer. No AX-12 or PWM I/O here.
    // -----------------------------------------------------------------------------------------

    /// Feeds one byte received on the RS485 bus at `now_us`. Returns the answer to send at
    /// once, if this byte completed a question to this board.
    pub fn on_bus_byte(&mut self, byte: u8, now_us: u64) -> BusOutput {
        let mut out = BusOutput::default();
        self.last_rx_us = now_us;
        self.line_quiet = false;
        let first = self.decoder.push(byte);
        self.drain_decoder(first, now_us, &mut out);
        out
    }

    /// Discards a partial frame once the bus has been silent for
    /// [`MfConfig::bus_idle_timeout_us`] since the last byte (as [`on_bus_idle`](Self::on_bus_idle)).
    /// For the periodic path: calling it early or often is harmless, and it acts once per
    /// silence.
    pub fn check_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let silent = now_us.saturating_sub(self.last_rx_us);
        if self.line_quiet || silent < u64::from(self.config.bus_idle_timeout_us) {
            return BusOutput::default();
        }
        self.line_quiet = true;
        self.on_bus_idle(now_us)
    }

    /// The bus went idle (no byte for the idle timeout): a partial frame is discarded.
    pub fn on_bus_idle(&mut self, now_us: u64) -> BusOutput {
        let mut out = BusOutput::default();
        let first = self.decoder.idle();
        self.drain_decoder(first, now_us, &mut out);
        out
    }

    fn drain_decoder(
        &mut self,
        first: Option<Result<Frame, DecodeError>>,
        now_us: u64,
        out: &mut BusOutput,
    ) {
        let mut event = first;
        // A rescan can reveal further frames; bounded (a frame needs at least 8 bytes and
        // the decoder buffers at most one frame's worth).
        for _ in 0..(MAX_FRAME / NOTHING_TO_SEND_LEN + 1) {
            match event {
                None => return,
                Some(r) => self.on_event(r, now_us, out),
            }
            event = self.decoder.poll();
        }
    }

    fn on_event(&mut self, event: Result<Frame, DecodeError>, now_us: u64, out: &mut BusOutput) {
        let frame = match event {
            Ok(f) => f,
            Err(e) => {
                let s = &mut self.stats;
                let counter = match e {
                    DecodeError::BadCrc { .. } => &mut s.bad_crc,
                    DecodeError::TooLong { .. } => &mut s.too_long,
                    DecodeError::Truncated { .. } => &mut s.truncated,
                    DecodeError::UnsupportedVersion { .. } => &mut s.unsupported_version,
                    DecodeError::InvalidAddress { .. } => &mut s.invalid_address,
                    DecodeError::UnknownInstruction { .. } => &mut s.unknown_instruction,
                    _ => &mut s.malformed,
                };
                *counter = counter.wrapping_add(1);
                return;
            }
        };
        self.stats.frames_ok = self.stats.frames_ok.wrapping_add(1);
        if !frame.dst.reaches(self.address) || frame.src != Address::IA {
            self.stats.frames_ignored = self.stats.frames_ignored.wrapping_add(1);
            return;
        }
        self.stats.frames_for_me = self.stats.frames_for_me.wrapping_add(1);
        let unicast = !frame.dst.is_broadcast();
        if unicast {
            out.question_end = true;
        }
        let reply: Option<Message> = match &frame.message {
            Message::Poll(p) if unicast => {
                let answer = self.poll_answer(p.budget);
                self.stats.polls_answered = self.stats.polls_answered.wrapping_add(1);
                out.answer = Some(answer);
                None
            }
            Message::MoveServos(m) => {
                let problem = self.apply_move(m, now_us);
                let code = Instruction::MoveServos.code();
                match (unicast, problem) {
                    (true, None) => Some(Ack { instruction: code }.into()),
                    (true, Some(error)) => Some(
                        Nack {
                            instruction: code,
                            error,
                        }
                        .into(),
                    ),
                    (false, Some(error)) => {
                        self.queue(Report::Nack(Nack {
                            instruction: code,
                            error,
                        }));
                        None
                    }
                    (false, None) => None,
                }
            }
            other => {
                // An order for MF boards that this state machine does not implement: refuse it
                // when addressed to us (broadcasts are never answered).
                let info = other.instruction().info();
                if unicast
                    && info.from.contains(NodeKind::Ia)
                    && info.to.contains(NodeKind::MultiFunction)
                {
                    Some(
                        Nack {
                            instruction: other.instruction().code(),
                            error: NackCode::NotSupported,
                        }
                        .into(),
                    )
                } else {
                    None
                }
            }
        };
        if let Some(msg) = reply {
            let mut answer = Answer::new();
            if push_frame(&mut answer, self.address, &msg) {
                self.stats.orders_answered = self.stats.orders_answered.wrapping_add(1);
                out.answer = Some(answer);
            }
        }
    }

    /// Builds the answer to a `Poll`: up to `budget` queued reports (oldest first), then
    /// `NothingToSend` if the queue emptied before the budget was used.
    fn poll_answer(&mut self, budget: u8) -> Answer {
        let budget = budget.clamp(1, bus_protocol::timing::MAX_POLL_BUDGET);
        let mut answer = Answer::new();
        let mut sent = 0u8;
        while sent < budget {
            let Some(report) = self.reports.front().copied() else {
                break;
            };
            let mut buf = [0u8; MAX_FRAME];
            let Ok(n) = Frame::new(self.address, Address::IA, report.message()).encode(&mut buf)
            else {
                // Cannot happen (reports are small); never block the queue on it.
                self.reports.pop_front();
                self.stats.reports_dropped = self.stats.reports_dropped.wrapping_add(1);
                continue;
            };
            // Keep room for the closing NothingToSend.
            if answer.len() + n + NOTHING_TO_SEND_LEN > MAX_FRAME {
                break;
            }
            let _ = answer.extend_from_slice(buf.get(..n).unwrap_or(&[]));
            self.reports.pop_front();
            sent += 1;
        }
        if sent < budget && self.reports.is_empty() {
            push_frame(&mut answer, self.address, &NothingToSend {}.into());
        }
        answer
    }

    fn queue(&mut self, report: Report) {
        if self.reports.push_back(report).is_err() {
            self.stats.reports_dropped = self.stats.reports_dropped.wrapping_add(1);
        }
    }

    /// Takes the entries of `m` for this board; returns the reason to refuse part of it.
    fn apply_move(&mut self, m: &MoveServos, now_us: u64) -> Option<NackCode> {
        let mut problem: Option<NackCode> = None;
        let mut any = false;
        let duration_us = m.time_ms as u64 * 1000;
        for s in m.for_board(self.address) {
            any = true;
            let local = s.id.local();
            if !self.config.is_fitted(local.local_id()) {
                problem = Some(NackCode::InvalidServo);
                continue;
            }
            match local {
                LocalServo::Pwm(ch) => {
                    let Some(c) = self.pwm.get_mut(ch as usize) else {
                        problem = Some(NackCode::InvalidServo);
                        continue;
                    };
                    if !(self.config.pwm_min..=self.config.pwm_max).contains(&s.destination) {
                        problem.get_or_insert(NackCode::OutOfRange);
                        continue;
                    }
                    c.from = c.at(now_us);
                    c.to = s.destination;
                    c.t0_us = now_us;
                    c.t1_us = now_us.saturating_add(duration_us);
                    c.driven = true;
                }
                LocalServo::Ax12(id) => {
                    let Some(slot) = self
                        .ax12
                        .get_mut((id as usize).wrapping_sub(AX12_FIRST_ID as usize))
                    else {
                        problem = Some(NackCode::InvalidServo);
                        continue;
                    };
                    if s.destination > AX12_VALUE_MAX || s.max_torque > AX12_VALUE_MAX {
                        problem.get_or_insert(NackCode::OutOfRange);
                        continue;
                    }
                    slot.goal = s.destination;
                    slot.torque = s.max_torque;
                    slot.deadline_us = now_us.saturating_add(duration_us);
                    slot.generation = slot.generation.wrapping_add(1);
                    slot.state = SlotState::NeedRead;
                }
            }
        }
        if any {
            self.stats.moves = self.stats.moves.wrapping_add(1);
        }
        problem
    }

    // -----------------------------------------------------------------------------------------
    // Periodic path: PWM ramps and the AX-12 sequencer.
    // -----------------------------------------------------------------------------------------

    /// Periodic work (every ~1 ms): updates the PWM ramps and runs the AX-12 sequencer.
    /// Never blocks: it only handles what the port has already received.
    pub fn poll(&mut self, now_us: u64, pwm: &mut impl ServoPwm, ax12: &mut impl Ax12Port) {
        let frame = u64::from(self.config.pwm_update_us);
        for (ch, c) in self.pwm.iter_mut().enumerate() {
            if !c.driven {
                continue;
            }
            let p = c.at(now_us);
            // Once per servo frame during a ramp; at once for its start and its end.
            let due = c.output_at_us < c.t0_us
                || now_us >= c.t1_us
                || now_us.saturating_sub(c.output_at_us) >= frame;
            if p != c.output && due {
                c.output = p;
                c.output_at_us = now_us;
                pwm.set_pulse(ch as u8, p);
            }
        }
        self.run_ax12(now_us, ax12);
    }

    fn run_ax12(&mut self, now_us: u64, port: &mut impl Ax12Port) {
        for _ in 0..AX12_STEPS_PER_POLL {
            let Some(mut txn) = self.txn.take() else {
                // Nothing in flight: discard stray bytes, start the next transaction.
                self.drain_stray(port);
                if !self.start_next(now_us, port) {
                    return;
                }
                continue;
            };
            let mut event = None;
            for _ in 0..AX12_BYTES_PER_STEP {
                let Some(b) = port.recv() else { break };
                txn.got_bytes = true;
                if let Some(e) = self.status.push(b) {
                    event = Some(e);
                    break;
                }
            }
            let result = match event {
                Some(Ok(st)) => check_status(&st, &txn),
                Some(Err(dynamixel::DecodeError::BadChecksum { .. })) => {
                    Err(Failure::retry(ServoFault::BadChecksum, 0))
                }
                Some(Err(_)) => Err(Failure::retry(ServoFault::BadPacket, 0)),
                None => {
                    if now_us.saturating_sub(txn.sent_at_us)
                        < self.config.ax12_status_timeout_us as u64
                    {
                        self.txn = Some(txn);
                        return;
                    }
                    let fault = if txn.got_bytes {
                        ServoFault::BadPacket
                    } else {
                        ServoFault::NoResponse
                    };
                    Err(Failure::retry(fault, 0))
                }
            };
            match result {
                Ok(position) => self.txn_succeeded(&txn, position),
                Err(f) if f.retryable && txn.attempt < self.config.ax12_retries => {
                    txn.attempt += 1;
                    self.stats.ax12_retries = self.stats.ax12_retries.wrapping_add(1);
                    self.transmit(&mut txn, now_us, port);
                    self.txn = Some(txn);
                }
                Err(f) => self.txn_failed(&txn, f),
            }
        }
    }

    fn drain_stray(&mut self, port: &mut impl Ax12Port) {
        for _ in 0..AX12_BYTES_PER_STEP {
            if port.recv().is_none() {
                break;
            }
            self.stats.ax12_stray_bytes = self.stats.ax12_stray_bytes.wrapping_add(1);
        }
    }

    /// Starts the next transaction: every pending READ first, then the WRITEs back to back,
    /// so the servos of one message start moving as close together as possible.
    fn start_next(&mut self, now_us: u64, port: &mut impl Ax12Port) -> bool {
        let pick = |state| self.ax12.iter().position(|s| s.state == state);
        let (slot, kind) = match (pick(SlotState::NeedRead), pick(SlotState::NeedWrite)) {
            (Some(i), _) => (i, TxnKind::Read),
            (None, Some(i)) => (i, TxnKind::Write),
            (None, None) => return false,
        };
        let s = self.ax12[slot];
        let id = AX12_FIRST_ID + slot as u8;
        let packet = match (kind, s.present) {
            (TxnKind::Read, _) => Ok(InstructionPacket::read(id, addr::PRESENT_POSITION, 2)),
            (TxnKind::Write, Some(present)) => {
                let remaining_ms = s.deadline_us.saturating_sub(now_us) / 1000;
                let time_ms = remaining_ms.min(u16::MAX as u64) as u16;
                let speed = dynamixel::moving_speed_for(present, s.goal, time_ms);
                let mut data = [0u8; 6];
                data[..2].copy_from_slice(&s.goal.to_le_bytes());
                data[2..4].copy_from_slice(&speed.to_le_bytes());
                data[4..].copy_from_slice(&s.torque.to_le_bytes());
                let len = if s.torque == 0 { 4 } else { 6 };
                InstructionPacket::write(id, addr::GOAL_POSITION, &data[..len])
            }
            (TxnKind::Write, None) => {
                // Cannot happen (a WRITE always follows a successful READ): read again.
                self.ax12[slot].state = SlotState::NeedRead;
                return true;
            }
        };
        let mut buf = [0u8; AX12_PACKET_MAX];
        let encoded = packet.and_then(|p| p.encode(&mut buf));
        let Some(bytes) = encoded.ok().and_then(|n| buf.get(..n)) else {
            // Cannot happen (fixed small packets); drop the job rather than loop on it.
            self.ax12[slot].state = SlotState::Idle;
            return true;
        };
        let mut txn = Txn {
            slot,
            kind,
            generation: s.generation,
            attempt: 0,
            sent_at_us: now_us,
            got_bytes: false,
            packet: Vec::from_slice(bytes).unwrap_or_default(),
        };
        self.transmit(&mut txn, now_us, port);
        self.txn = Some(txn);
        true
    }

    fn transmit(&mut self, txn: &mut Txn, now_us: u64, port: &mut impl Ax12Port) {
        self.drain_stray(port);
        self.status.reset();
        txn.sent_at_us = now_us;
        txn.got_bytes = false;
        port.send(&txn.packet);
        self.stats.ax12_sent = self.stats.ax12_sent.wrapping_add(1);
    }

    fn txn_succeeded(&mut self, txn: &Txn, position: Option<u16>) {
        let Some(slot) = self.ax12.get_mut(txn.slot) else {
            return;
        };
        let current = slot.generation == txn.generation;
        match txn.kind {
            TxnKind::Read => {
                slot.present = position;
                // A fresh position serves a newer order too.
                slot.state = SlotState::NeedWrite;
            }
            TxnKind::Write => {
                if current {
                    slot.state = SlotState::Idle;
                }
            }
        }
        if slot.faulty {
            slot.faulty = false;
            let position = slot.present.unwrap_or(0);
            self.report_servo(txn.slot, ServoFault::Ok, 0, position);
        }
    }

    fn txn_failed(&mut self, txn: &Txn, f: Failure) {
        self.stats.ax12_failures = self.stats.ax12_failures.wrapping_add(1);
        let Some(slot) = self.ax12.get_mut(txn.slot) else {
            return;
        };
        if slot.generation == txn.generation {
            slot.state = SlotState::Idle;
        }
        slot.faulty = true;
        let position = slot.present.unwrap_or(0);
        self.report_servo(txn.slot, f.fault, f.device_error, position);
    }

    fn report_servo(&mut self, slot: usize, fault: ServoFault, device_error: u8, position: u16) {
        let local = LocalServo::Ax12(AX12_FIRST_ID + slot as u8);
        if let Ok(servo) = GlobalServoId::from_parts(self.address, local) {
            self.queue(Report::Servo(ServoStatus {
                servo,
                fault,
                device_error,
                position,
            }));
        }
    }
}

/// Encodes `msg` from `me` to the IA at the end of `answer`; `false` if it does not fit.
fn push_frame(answer: &mut Answer, me: Address, msg: &Message) -> bool {
    let mut buf = [0u8; MAX_FRAME];
    match Frame::new(me, Address::IA, msg.clone()).encode(&mut buf) {
        Ok(n) => buf
            .get(..n)
            .is_some_and(|b| answer.extend_from_slice(b).is_ok()),
        Err(_) => false,
    }
}

/// Checks a status packet against the transaction; returns the position read, if any.
fn check_status(st: &StatusPacket, txn: &Txn) -> Result<Option<u16>, Failure> {
    let expected_id = AX12_FIRST_ID + txn.slot as u8;
    if st.id != expected_id {
        return Err(Failure::retry(ServoFault::BadPacket, 0));
    }
    let bits = st.error.bits();
    if st.error.contains(ErrorFlags::CHECKSUM) {
        // The servo received our instruction corrupted: send it again.
        return Err(Failure::retry(ServoFault::BadChecksum, bits));
    }
    if !st.error.is_empty() {
        return Err(Failure {
            fault: ServoFault::DeviceError,
            device_error: bits,
            retryable: false,
        });
    }
    match txn.kind {
        TxnKind::Read => match (st.params.len(), st.param_u16(0)) {
            (2, Some(p)) => Ok(Some(p)),
            _ => Err(Failure::retry(ServoFault::BadPacket, 0)),
        },
        TxnKind::Write if st.params.is_empty() => Ok(None),
        TxnKind::Write => Err(Failure::retry(ServoFault::BadPacket, 0)),
    }
}
