//! AX-12 servo model answering Dynamixel protocol 1.0, and the half-duplex bus of several.
//!
//! The protocol (packets, decoders) and the control table (addresses, sizes, areas, defaults,
//! access) come from the [`dynamixel`] crate; this module only adds behaviour.
//!
//! # Modelling decisions
//!
//! **Time.** Every entry point takes `now_us` (µs). [`Ax12::step`] advances the motion;
//! instructions are executed at the `now_us` they arrive with (the servo is stepped to that
//! instant first). A reply is *due* at `arrival + Return Delay Time × 2 µs` and
//! [`Ax12::poll`] hands it out from then on. Wire time of the reply itself is not modelled
//! here: the bus hub serialises bytes at the configured baud rate.
//!
//! **Motion (joint mode).** Present position moves toward the goal at the commanded moving
//! speed, with no acceleration phase, and stops exactly on the goal (compliance margins and
//! slopes are stored but not modelled). Speed units are the crate's: 1 unit = 0.111 rpm, so
//! 1 unit ≈ 2.271 position units per second, and **0 means maximum speed** (as 1023,
//! ≈ 113.6 rpm, the no-load top speed). The integration is exact integer arithmetic (1 position
//! unit = 3·10¹¹ internal steps, 1 speed unit = 681 318 internal steps per µs), so the result
//! does not depend on how often `step` is called: a move of `d` units at speed `s` takes
//! `ceil(d · 3·10¹¹ / (681 318 · s))` µs, which is [`dynamixel::units::move_time_ms`] to within
//! its 1 ms rounding.
//!
//! **Wheel mode.** CW and CCW angle limits both 0: moving speed bits 0-9 are the speed
//! (0 = stop), bit 10 the direction (1 = CW, position decreasing); position wraps over 0..1024.
//!
//! **Torque.** Torque Enable (24) off: the servo is limp and stays where it is (no external
//! forces are modelled), Moving = 0. Writing Goal Position sets Torque Enable to 1, like the
//! real servo. The available torque is `min(Torque Limit (34), Max Torque (14))`. Moving at the
//! top speed with no load needs [`NO_LOAD_TORQUE_AT_MAX_SPEED`] (≈ 25 % of full torque,
//! friction and back-EMF), proportionally less at lower speeds; with less torque available the
//! speed saturates at what the torque allows. An optional external load
//! ([`Ax12::set_external_load`]) adds to the torque needed; if it reaches the available torque,
//! the servo stalls and reports the overload error bit.
//!
//! **Present Load (40).** While torque is on: magnitude = torque used =
//! `min(available, speed × 256 / 1023 + external load)` (0 at rest without external load),
//! bit 10 set when moving CW (position decreasing).
//!
//! **Present Speed (38).** The speed actually moved at (moving-speed units, bit 10 = CW), 0 at
//! rest.
//!
//! **Voltage / temperature.** Present Voltage defaults to 120 (12.0 V), Present Temperature to
//! 25 °C; both are set by the test or plant ([`Ax12::set_voltage_decivolts`],
//! [`Ax12::set_temperature_c`]). Outside the EEPROM limits (12/13, 11) they raise the input
//! voltage / overheating bits in every status. A condition whose bit is set in Alarm Shutdown
//! (18) sets Torque Limit to 0, as the real servo does.
//!
//! **Errors.** Status error byte = the instruction's own error | the current conditions
//! (voltage, temperature, overload).
//! - WRITE / REG_WRITE / SYNC_WRITE entry touching a read-only byte, a reserved byte
//!   (10, 19-23, 45) or, when Lock (47) is 1, the EEPROM area → **instruction** error, nothing
//!   written.
//! - Address + length past the table (50 bytes), or READ of length 0 → **range** error, nothing
//!   read or written.
//! - A value out of the register's range (ID > 253, a position/speed/torque > 1023, status
//!   return level > 2, an enable > 1, …) → **range** error, nothing written.
//! - Goal position outside the CW/CCW angle limits → **angle limit** error; the goal is
//!   clamped into the limits and the move executed.
//! - ACTION with nothing registered, undefined instruction, parameters that do not fit the
//!   instruction → **instruction** error; bad checksum → **checksum** error (the bus answers
//!   those only at status return level 2, and only to a unicast ID it can read).
//! - WRITE applies bytes one by one into the image, so writing only the low byte of a 2-byte
//!   register is allowed (the high byte is kept).
//! - Lock: once 1 it stays 1 until power-off (writing 0 is accepted and ignored).
//!
//! **REG_WRITE / ACTION.** One registered write per servo (a new REG_WRITE replaces it),
//! validated at REG_WRITE time, applied at ACTION; Registered (44) is 1 in between.
//!
//! **RESET.** Like the real AX-12: the whole table returns to factory defaults, **including
//! ID = 1** and baud rate 1 (1 Mbps); torque goes off and Goal Position is set to the present
//! position (the servo does not jump when torque is enabled again). The physical state
//! (position, voltage, temperature) is kept. The reply to RESET is sent with the old ID and the
//! old return delay, before the reset takes effect.
//!
//! **Power-up** ([`Ax12::new`]): factory table with the given ID, Goal Position = present
//! position (512 by default, see [`Ax12::with_position`]), Torque Limit = Max Torque.
//!
//! **Reply settings.** A reply uses the ID, status return level and return delay as they are
//! *after* the instruction (a WRITE of the ID answers from the new ID; writing level 0 is not
//! answered), except RESET's reply (settings before the reset).
//!
//! **Status return level** (16): 0 = answer PING only, 1 = PING and READ, 2 = all
//! ([`InstructionPacket::expects_status`]); a broadcast (0xFE) is executed and never answered.

use std::collections::VecDeque;

use dynamixel::{
    addr, default_image, register_at, register_containing, units, Access, Area, Command,
    DecodeError, ErrorFlags, InstructionDecoder, InstructionPacket, StatusPacket, BROADCAST_ID,
    CONTROL_TABLE_SIZE, MAX_ID, MAX_PACKET,
};

/// Internal position steps per position unit.
const FINE_PER_UNIT: u64 = 300_000_000_000;
/// Internal position steps per µs per moving-speed unit
/// (0.111 rpm × 6 °/s/rpm × 1023/300 unit/° × 3·10¹¹ / 10⁶).
const FINE_PER_US_PER_SPEED: u64 = 681_318;
/// One turn in wheel mode (1024 position units).
const WHEEL_TURN_FINE: u64 = 1024 * FINE_PER_UNIT;

/// Torque units (of 1023) needed to turn at the top speed with no load.
pub const NO_LOAD_TORQUE_AT_MAX_SPEED: u16 = 256;
/// Default present voltage, 0.1 V units (12.0 V).
pub const DEFAULT_VOLTAGE_DV: u8 = 120;
/// Default present temperature, °C.
pub const DEFAULT_TEMPERATURE_C: u8 = 25;
/// Default bus idle gap (µs) after which a partial packet is dropped as truncated.
pub const DEFAULT_IDLE_GAP_US: u64 = 2_000;

const SPEED_MAX: u16 = units::SPEED_MAX;
const CW_BIT: u16 = 0x400;

/// A snapshot of one servo, for assertions and plant publishing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ax12State {
    /// Current bus ID.
    pub id: u8,
    /// Present position, 0..=1023 (300°).
    pub present_position: u16,
    /// Goal position, 0..=1023 (after angle-limit clamping).
    pub goal_position: u16,
    /// Moving flag (46).
    pub moving: bool,
    /// Present speed, moving-speed units, positive CCW (position increasing), negative CW.
    pub speed: i16,
    /// Present load, torque units (of 1023), positive CCW, negative CW.
    pub load: i16,
    /// Torque enable (24).
    pub torque_enabled: bool,
}

/// One AX-12 servo.
#[derive(Debug, Clone)]
pub struct Ax12 {
    table: [u8; CONTROL_TABLE_SIZE],
    /// Position in internal steps (joint: 0..=1023·FINE; wheel: 0..1024·FINE).
    pos_fine: u64,
    last_us: Option<u64>,
    registered: Option<(u8, Vec<u8>)>,
    pending: VecDeque<(u64, Vec<u8>)>,
    voltage_dv: u8,
    temperature_c: u8,
    external_load: u16,
    overload: bool,
    /// Speed used over the last step (units, bit 10 = CW).
    speed_raw: u16,
    load_raw: u16,
}

impl Ax12 {
    /// A servo as at power-up, with bus ID `id`, at the centre (512).
    pub fn new(id: u8) -> Self {
        Self::with_position(id, 512)
    }

    /// A servo as at power-up, with bus ID `id`, at `position` (clamped to 0..=1023).
    pub fn with_position(id: u8, position: u16) -> Self {
        let mut s = Ax12 {
            table: default_image(),
            pos_fine: position.min(units::POSITION_MAX) as u64 * FINE_PER_UNIT,
            last_us: None,
            registered: None,
            pending: VecDeque::new(),
            voltage_dv: DEFAULT_VOLTAGE_DV,
            temperature_c: DEFAULT_TEMPERATURE_C,
            external_load: 0,
            overload: false,
            speed_raw: 0,
            load_raw: 0,
        };
        s.table[addr::ID as usize] = id;
        s.power_up_ram();
        s
    }

    /// RAM initialisation at power-up and after RESET.
    fn power_up_ram(&mut self) {
        self.registered = None;
        self.overload = false;
        let max_torque = self.get(addr::MAX_TORQUE);
        self.set(addr::TORQUE_LIMIT, max_torque);
        self.update_registers();
        let present = self.get(addr::PRESENT_POSITION);
        self.set(addr::GOAL_POSITION, present);
        self.update_registers();
    }

    /// Current bus ID (control table address 3).
    pub fn id(&self) -> u8 {
        self.table[addr::ID as usize]
    }

    /// The whole control table image (addresses 0..=49).
    pub fn table(&self) -> &[u8; CONTROL_TABLE_SIZE] {
        &self.table
    }

    /// The register starting at `address` (1 or 2 bytes, little-endian); `None` if no register
    /// starts there.
    pub fn register(&self, address: u8) -> Option<u16> {
        register_at(address).map(|_| self.get(address))
    }

    /// Status return level (16).
    pub fn status_return_level(&self) -> u8 {
        self.table[addr::STATUS_RETURN_LEVEL as usize]
    }

    /// Return delay (5) in µs: the register × 2 µs.
    pub fn return_delay_us(&self) -> u64 {
        self.table[addr::RETURN_DELAY_TIME as usize] as u64 * 2
    }

    /// Sets the supply voltage seen by the servo (0.1 V units).
    pub fn set_voltage_decivolts(&mut self, dv: u8) {
        self.voltage_dv = dv;
        self.update_registers();
    }

    /// Sets the internal temperature (°C).
    pub fn set_temperature_c(&mut self, c: u8) {
        self.temperature_c = c;
        self.update_registers();
    }

    /// Sets a static external load opposing the motion (torque units of 1023).
    pub fn set_external_load(&mut self, load: u16) {
        self.external_load = load.min(1023);
        self.update_registers();
    }

    /// A snapshot for assertions.
    pub fn state(&self) -> Ax12State {
        Ax12State {
            id: self.id(),
            present_position: self.get(addr::PRESENT_POSITION),
            goal_position: self.get(addr::GOAL_POSITION),
            moving: self.table[addr::MOVING as usize] != 0,
            speed: units::signed_present(self.get(addr::PRESENT_SPEED)),
            load: units::signed_present(self.get(addr::PRESENT_LOAD)),
            torque_enabled: self.table[addr::TORQUE_ENABLE as usize] != 0,
        }
    }

    /// Time at which the next queued reply is due, if any.
    pub fn next_reply_due(&self) -> Option<u64> {
        self.pending.front().map(|(t, _)| *t)
    }

    /// The next reply (a whole encoded status packet) once its return delay has elapsed.
    pub fn poll(&mut self, now_us: u64) -> Option<Vec<u8>> {
        match self.pending.front() {
            Some((due, _)) if *due <= now_us => self.pending.pop_front().map(|(_, b)| b),
            _ => None,
        }
    }

    /// Drops every queued reply (e.g. the servo was unplugged).
    pub fn clear_replies(&mut self) {
        self.pending.clear();
    }

    /// Advances the motion to `now_us`.
    pub fn step(&mut self, now_us: u64) {
        let dt = match self.last_us {
            Some(last) if now_us > last => now_us - last,
            _ => 0,
        };
        self.last_us = Some(self.last_us.map_or(now_us, |l| l.max(now_us)));
        self.advance(dt);
        self.update_registers();
    }

    /// Executes a decoded instruction packet that arrived (its last byte) at `now_us`; queues
    /// the reply the status return level calls for.
    pub fn on_instruction(&mut self, packet: &InstructionPacket, now_us: u64) {
        let my_id = self.id();
        if packet.id != my_id && packet.id != BROADCAST_ID {
            return;
        }
        self.step(now_us);
        // The reply of RESET leaves with the settings before the reset; any other reply with
        // those after the instruction (a WRITE of the ID answers from the new ID).
        let before = (my_id, self.status_return_level(), self.return_delay_us());
        let mut params: Vec<u8> = Vec::new();
        let error = match &packet.command {
            Command::Ping => ErrorFlags::NONE,
            Command::Read { address, length } => match self.read(*address, *length) {
                Ok(d) => {
                    params = d;
                    ErrorFlags::NONE
                }
                Err(e) => e,
            },
            Command::Write { address, data } => self.write(*address, data),
            Command::RegWrite { address, data } => {
                let e = self.check_write(*address, data);
                if e.is_empty() {
                    self.registered = Some((*address, data.to_vec()));
                }
                e
            }
            Command::Action => match self.registered.take() {
                Some((a, d)) => match self.check_write(a, &d) {
                    e if e.is_empty() => self.apply_write(a, &d),
                    e => e,
                },
                None => ErrorFlags::INSTRUCTION,
            },
            Command::Reset => {
                self.factory_reset();
                ErrorFlags::NONE
            }
            Command::SyncWrite { address, .. } => {
                let mine: Vec<Vec<u8>> = packet
                    .command
                    .sync_entries()
                    .filter(|(id, _)| *id == my_id)
                    .map(|(_, d)| d.to_vec())
                    .collect();
                for d in mine {
                    self.write(*address, &d);
                }
                ErrorFlags::NONE
            }
            _ => ErrorFlags::INSTRUCTION,
        };
        self.update_registers();
        let (id, level, delay) = if matches!(packet.command, Command::Reset) {
            before
        } else {
            (
                self.id(),
                self.status_return_level(),
                self.return_delay_us(),
            )
        };
        if packet.expects_status(level) {
            self.queue_status(id, error, &params, now_us + delay);
        }
    }

    /// A packet addressed to `id` that could not be executed (bad checksum, undefined
    /// instruction, bad parameters) arrived at `now_us`: answers with `error` at status return
    /// level 2 if `id` is this servo's.
    pub fn on_rejected_packet(&mut self, id: u8, error: ErrorFlags, now_us: u64) {
        if id != self.id() || self.status_return_level() < 2 {
            return;
        }
        self.step(now_us);
        let due = now_us + self.return_delay_us();
        self.queue_status(id, error, &[], due);
    }

    fn queue_status(&mut self, id: u8, error: ErrorFlags, params: &[u8], due: u64) {
        let error = error | self.conditions();
        let Ok(status) = StatusPacket::with_params(id, error, params) else {
            return;
        };
        let mut buf = [0u8; MAX_PACKET];
        if let Ok(n) = status.encode(&mut buf) {
            // Keep the queue ordered by due time (a shorter delay set in between).
            let at = self.pending.partition_point(|(t, _)| *t <= due);
            self.pending.insert(at, (due, buf[..n].to_vec()));
        }
    }

    fn factory_reset(&mut self) {
        self.table = default_image();
        self.power_up_ram();
    }

    fn get(&self, address: u8) -> u16 {
        let lo = self.table.get(address as usize).copied().unwrap_or(0) as u16;
        match register_at(address) {
            Some(r) if r.size == 2 => {
                let hi = self.table.get(address as usize + 1).copied().unwrap_or(0) as u16;
                lo | hi << 8
            }
            _ => lo,
        }
    }

    fn set(&mut self, address: u8, value: u16) {
        let [lo, hi] = value.to_le_bytes();
        let size = register_at(address).map_or(1, |r| r.size);
        if let Some(b) = self.table.get_mut(address as usize) {
            *b = lo;
        }
        if size == 2 {
            if let Some(b) = self.table.get_mut(address as usize + 1) {
                *b = hi;
            }
        }
    }

    fn read(&self, address: u8, length: u8) -> Result<Vec<u8>, ErrorFlags> {
        let start = address as usize;
        let end = start + length as usize;
        if length == 0 || end > CONTROL_TABLE_SIZE {
            return Err(ErrorFlags::RANGE);
        }
        Ok(self.table[start..end].to_vec())
    }

    fn is_wheel_mode_image(img: &[u8; CONTROL_TABLE_SIZE]) -> bool {
        img[addr::CW_ANGLE_LIMIT as usize..addr::CCW_ANGLE_LIMIT as usize + 2]
            .iter()
            .all(|&b| b == 0)
    }

    /// Whether writing `data` at `address` would be accepted (no byte written).
    fn check_write(&self, address: u8, data: &[u8]) -> ErrorFlags {
        let start = address as usize;
        let end = start + data.len();
        if data.is_empty() || end > CONTROL_TABLE_SIZE {
            return ErrorFlags::RANGE;
        }
        let locked = self.table[addr::LOCK as usize] != 0;
        let mut img = self.table;
        for (i, &b) in data.iter().enumerate() {
            let a = (start + i) as u8;
            match register_containing(a) {
                None => return ErrorFlags::INSTRUCTION,
                Some(r) if r.access == Access::R => return ErrorFlags::INSTRUCTION,
                Some(r) if locked && r.area == Area::Eeprom => return ErrorFlags::INSTRUCTION,
                Some(_) => img[start + i] = b,
            }
        }
        let wheel = Self::is_wheel_mode_image(&img);
        let value = |a: u8| -> u16 {
            let lo = img[a as usize] as u16;
            match register_at(a) {
                Some(r) if r.size == 2 => lo | (img[a as usize + 1] as u16) << 8,
                _ => lo,
            }
        };
        let mut touched = data
            .iter()
            .enumerate()
            .filter_map(|(i, _)| register_containing((start + i) as u8));
        let bad = touched.any(|r| {
            let v = value(r.address);
            match r.address {
                addr::ID => v > MAX_ID as u16,
                addr::BAUD_RATE | addr::RETURN_DELAY_TIME => v > 254,
                addr::CW_ANGLE_LIMIT
                | addr::CCW_ANGLE_LIMIT
                | addr::MAX_TORQUE
                | addr::GOAL_POSITION
                | addr::TORQUE_LIMIT
                | addr::PUNCH => v > 1023,
                addr::MOVING_SPEED => v > if wheel { 2047 } else { 1023 },
                addr::HIGHEST_LIMIT_TEMPERATURE => v > 150,
                addr::LOWEST_LIMIT_VOLTAGE | addr::HIGHEST_LIMIT_VOLTAGE => {
                    !(50..=250).contains(&v)
                }
                addr::STATUS_RETURN_LEVEL => v > 2,
                addr::ALARM_LED | addr::ALARM_SHUTDOWN => v > 0x7F,
                addr::TORQUE_ENABLE | addr::LED | addr::LOCK => v > 1,
                addr::CW_COMPLIANCE_SLOPE | addr::CCW_COMPLIANCE_SLOPE => v > 254,
                _ => false,
            }
        });
        if bad {
            ErrorFlags::RANGE
        } else {
            ErrorFlags::NONE
        }
    }

    /// Checks, then applies.
    fn write(&mut self, address: u8, data: &[u8]) -> ErrorFlags {
        let e = self.check_write(address, data);
        if !e.is_empty() {
            return e;
        }
        self.apply_write(address, data)
    }

    /// Applies an already checked write and its side effects.
    fn apply_write(&mut self, address: u8, data: &[u8]) -> ErrorFlags {
        let start = address as usize;
        let end = start + data.len();
        let was_locked = self.table[addr::LOCK as usize] != 0;
        let Some(dst) = self.table.get_mut(start..end) else {
            return ErrorFlags::RANGE;
        };
        dst.copy_from_slice(data);
        if was_locked {
            self.table[addr::LOCK as usize] = 1;
        }
        let touches = |a: u8, size: usize| start < a as usize + size && (a as usize) < end;
        let mut error = ErrorFlags::NONE;
        if touches(addr::TORQUE_LIMIT, 2) && self.get(addr::TORQUE_LIMIT) > 0 {
            self.overload = false;
        }
        if touches(addr::GOAL_POSITION, 2) {
            self.table[addr::TORQUE_ENABLE as usize] = 1;
            if !self.wheel_mode() {
                let (lo, hi) = self.angle_limits();
                let goal = self.get(addr::GOAL_POSITION);
                if goal < lo || goal > hi {
                    self.set(addr::GOAL_POSITION, goal.clamp(lo, hi));
                    error.insert(ErrorFlags::ANGLE_LIMIT);
                }
            }
        }
        if touches(addr::CW_ANGLE_LIMIT, 4) && !self.wheel_mode() {
            // Leaving wheel mode: positions are 0..=1023 again.
            let max = units::POSITION_MAX as u64 * FINE_PER_UNIT;
            self.pos_fine = self.pos_fine.min(max);
        }
        self.update_registers();
        error
    }

    fn wheel_mode(&self) -> bool {
        Self::is_wheel_mode_image(&self.table)
    }

    fn angle_limits(&self) -> (u16, u16) {
        let cw = self.get(addr::CW_ANGLE_LIMIT);
        let ccw = self.get(addr::CCW_ANGLE_LIMIT);
        (cw.min(ccw), cw.max(ccw))
    }

    /// Torque available to the motor (units of 1023).
    fn torque_available(&self) -> u16 {
        if self.table[addr::TORQUE_ENABLE as usize] == 0 {
            return 0;
        }
        self.get(addr::TORQUE_LIMIT)
            .min(self.get(addr::MAX_TORQUE))
            .min(1023)
    }

    /// Speed reachable with the torque left after the external load.
    fn torque_limited_speed(&self, cmd: u16) -> u16 {
        let avail = self.torque_available();
        if self.external_load >= avail {
            return 0;
        }
        let spare = (avail - self.external_load) as u32;
        let max = (spare * SPEED_MAX as u32 / NO_LOAD_TORQUE_AT_MAX_SPEED as u32)
            .min(SPEED_MAX as u32) as u16;
        cmd.min(max)
    }

    fn advance(&mut self, dt: u64) {
        self.speed_raw = 0;
        self.load_raw = 0;
        let torque_on = self.table[addr::TORQUE_ENABLE as usize] != 0;
        if !torque_on {
            return;
        }
        let avail = self.torque_available();
        let raw_speed = self.get(addr::MOVING_SPEED);
        let (cmd, cw) = if self.wheel_mode() {
            (raw_speed & 0x3FF, raw_speed & CW_BIT != 0)
        } else {
            let goal = self.get(addr::GOAL_POSITION).min(units::POSITION_MAX) as u64;
            let goal_fine = goal * FINE_PER_UNIT;
            if goal_fine == self.pos_fine {
                self.load_raw = self.external_load.min(avail);
                return;
            }
            let cmd = match raw_speed & 0x3FF {
                0 => SPEED_MAX,
                s => s,
            };
            (cmd, goal_fine < self.pos_fine)
        };
        if cmd > 0 && self.external_load > 0 && self.external_load >= avail {
            self.overload = true;
        }
        let s = self.torque_limited_speed(cmd);
        let step =
            (dt as u128 * s as u128 * FINE_PER_US_PER_SPEED as u128).min(u64::MAX as u128) as u64;
        if self.wheel_mode() {
            let step = step % WHEEL_TURN_FINE;
            self.pos_fine = if cw {
                (self.pos_fine + WHEEL_TURN_FINE - step) % WHEEL_TURN_FINE
            } else {
                (self.pos_fine + step) % WHEEL_TURN_FINE
            };
        } else {
            let goal_fine =
                self.get(addr::GOAL_POSITION).min(units::POSITION_MAX) as u64 * FINE_PER_UNIT;
            let dist = self.pos_fine.abs_diff(goal_fine);
            let step = step.min(dist);
            self.pos_fine = if cw {
                self.pos_fine - step
            } else {
                self.pos_fine + step
            };
        }
        let arrived = !self.wheel_mode()
            && self.pos_fine
                == self.get(addr::GOAL_POSITION).min(units::POSITION_MAX) as u64 * FINE_PER_UNIT;
        if arrived {
            // Stopped on the goal at the end of the step: holding only.
            self.load_raw = self.external_load.min(avail);
            return;
        }
        let dir = if cw { CW_BIT } else { 0 };
        if s > 0 {
            self.speed_raw = s | dir;
        }
        let used = if s < cmd {
            // Torque-limited: all the available torque is in use.
            avail
        } else {
            (s as u32 * NO_LOAD_TORQUE_AT_MAX_SPEED as u32 / SPEED_MAX as u32) as u16
                + self.external_load
        };
        let used = used.min(avail);
        if used > 0 {
            self.load_raw = used | dir;
        }
    }

    /// Error bits of the servo's conditions (voltage, temperature, overload).
    fn conditions(&self) -> ErrorFlags {
        let mut e = ErrorFlags::NONE;
        let lo = self.table[addr::LOWEST_LIMIT_VOLTAGE as usize];
        let hi = self.table[addr::HIGHEST_LIMIT_VOLTAGE as usize];
        if self.voltage_dv < lo || self.voltage_dv > hi {
            e.insert(ErrorFlags::INPUT_VOLTAGE);
        }
        if self.temperature_c > self.table[addr::HIGHEST_LIMIT_TEMPERATURE as usize] {
            e.insert(ErrorFlags::OVERHEATING);
        }
        if self.overload {
            e.insert(ErrorFlags::OVERLOAD);
        }
        e
    }

    fn update_registers(&mut self) {
        let shutdown = self.conditions().bits() & self.table[addr::ALARM_SHUTDOWN as usize];
        if shutdown != 0 {
            self.set(addr::TORQUE_LIMIT, 0);
        }
        let mut present = ((self.pos_fine + FINE_PER_UNIT / 2) / FINE_PER_UNIT) as u16;
        if self.wheel_mode() {
            present %= 1024;
        }
        self.set(addr::PRESENT_POSITION, present.min(units::POSITION_MAX));
        let moving = self.table[addr::TORQUE_ENABLE as usize] != 0
            && if self.wheel_mode() {
                self.get(addr::MOVING_SPEED) & 0x3FF != 0
            } else {
                self.get(addr::GOAL_POSITION).min(units::POSITION_MAX) as u64 * FINE_PER_UNIT
                    != self.pos_fine
            };
        if self.table[addr::TORQUE_ENABLE as usize] == 0 {
            self.speed_raw = 0;
            self.load_raw = 0;
        }
        self.set(addr::PRESENT_SPEED, self.speed_raw);
        self.set(addr::PRESENT_LOAD, self.load_raw);
        self.table[addr::MOVING as usize] = moving as u8;
        self.table[addr::PRESENT_VOLTAGE as usize] = self.voltage_dv;
        self.table[addr::PRESENT_TEMPERATURE as usize] = self.temperature_c;
        self.table[addr::REGISTERED as usize] = self.registered.is_some() as u8;
    }
}

/// A fault to inject on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// The next reply of this ID is not sent (the instruction is still executed).
    DropReply,
    /// The next reply of this ID is sent with its checksum inverted.
    CorruptChecksum,
}

#[derive(Debug, Clone)]
struct Slot {
    servo: Ax12,
    absent: bool,
}

/// The half-duplex AX-12 bus: several servos behind one instruction decoder.
///
/// Bytes the board drives go to [`on_bytes`](Self::on_bytes); after a silence of
/// [`idle_gap_us`](Self::set_idle_gap_us) a partial packet is dropped (reported as
/// truncated). Decoded instructions go to every present servo (each acts on its own ID and
/// the broadcast); replies come out of [`poll`](Self::poll) once due, in due order, with
/// faults applied. An absent servo (unplugged) neither executes, moves, nor answers.
#[derive(Debug, Clone)]
pub struct Ax12Bus {
    slots: Vec<Slot>,
    decoder: InstructionDecoder,
    history: VecDeque<u8>,
    history_base: u64,
    last_byte_us: Option<u64>,
    idle_gap_us: u64,
    faults: Vec<(u8, Fault)>,
    decode_errors: Vec<DecodeError>,
    instructions: Vec<InstructionPacket>,
}

impl Default for Ax12Bus {
    fn default() -> Self {
        Self::new()
    }
}

const HISTORY: usize = 2 * MAX_PACKET;

impl Ax12Bus {
    /// An empty bus.
    pub fn new() -> Self {
        Ax12Bus {
            slots: Vec::new(),
            decoder: InstructionDecoder::new(),
            history: VecDeque::new(),
            history_base: 0,
            last_byte_us: None,
            idle_gap_us: DEFAULT_IDLE_GAP_US,
            faults: Vec::new(),
            decode_errors: Vec::new(),
            instructions: Vec::new(),
        }
    }

    /// A bus with one factory servo per ID (at position 512).
    pub fn with_ids(ids: &[u8]) -> Self {
        let mut bus = Self::new();
        for &id in ids {
            bus.add(Ax12::new(id));
        }
        bus
    }

    /// Plugs a servo in. Two servos with the same ID are allowed (both answer, as on a real
    /// bus, where their replies would collide).
    pub fn add(&mut self, servo: Ax12) {
        self.slots.push(Slot {
            servo,
            absent: false,
        });
    }

    /// Silence after which a partial packet is dropped (default [`DEFAULT_IDLE_GAP_US`]).
    pub fn set_idle_gap_us(&mut self, gap_us: u64) {
        self.idle_gap_us = gap_us;
    }

    /// The first servo whose current ID is `id`.
    pub fn servo(&self, id: u8) -> Option<&Ax12> {
        self.slots.iter().map(|s| &s.servo).find(|s| s.id() == id)
    }

    /// The first servo whose current ID is `id`, mutably (to set voltage, load, …).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut Ax12> {
        self.slots
            .iter_mut()
            .map(|s| &mut s.servo)
            .find(|s| s.id() == id)
    }

    /// Snapshots of every servo (absent ones included, frozen), in plug order.
    pub fn servos(&self) -> impl Iterator<Item = Ax12State> + '_ {
        self.slots.iter().map(|s| s.servo.state())
    }

    /// Unplugs (`true`) or plugs back (`false`) the servos with ID `id`. Unplugging drops
    /// their queued replies.
    pub fn set_absent(&mut self, id: u8, absent: bool) {
        for s in self.slots.iter_mut().filter(|s| s.servo.id() == id) {
            s.absent = absent;
            if absent {
                s.servo.clear_replies();
            }
        }
    }

    /// Injects `fault` on the next reply from `id` (faults queue up: two `DropReply` drop the
    /// next two replies).
    pub fn inject(&mut self, id: u8, fault: Fault) {
        self.faults.push((id, fault));
    }

    /// Drops the next reply of `id`.
    pub fn drop_next_reply(&mut self, id: u8) {
        self.inject(id, Fault::DropReply);
    }

    /// Inverts the checksum of the next reply of `id`.
    pub fn corrupt_next_reply(&mut self, id: u8) {
        self.inject(id, Fault::CorruptChecksum);
    }

    /// Decode errors seen so far (malformed bytes from the board).
    pub fn decode_errors(&self) -> &[DecodeError] {
        &self.decode_errors
    }

    /// Instruction packets decoded so far.
    pub fn instructions(&self) -> &[InstructionPacket] {
        &self.instructions
    }

    /// Advances every present servo to `now_us`.
    pub fn step(&mut self, now_us: u64) {
        self.check_idle(now_us);
        for s in self.slots.iter_mut().filter(|s| !s.absent) {
            s.servo.step(now_us);
        }
    }

    /// Bytes the board drove on the bus, whose last byte ended at `now_us`.
    pub fn on_bytes(&mut self, bytes: &[u8], now_us: u64) {
        self.check_idle(now_us);
        for &b in bytes {
            self.history.push_back(b);
            if self.history.len() > HISTORY {
                self.history.pop_front();
                self.history_base += 1;
            }
            if let Some(ev) = self.decoder.push(b) {
                self.handle(ev, now_us);
                while let Some(ev) = self.decoder.poll() {
                    self.handle(ev, now_us);
                }
            }
        }
        if !bytes.is_empty() {
            self.last_byte_us = Some(now_us);
        }
    }

    /// When the next reply is due, if any (for the rig's scheduler).
    pub fn next_reply_due(&self) -> Option<u64> {
        self.slots
            .iter()
            .filter(|s| !s.absent)
            .filter_map(|s| s.servo.next_reply_due())
            .min()
    }

    /// Every reply due by `now_us`, concatenated in due order (empty if none).
    pub fn poll(&mut self, now_us: u64) -> Vec<u8> {
        self.poll_packets(now_us).concat()
    }

    /// Every reply due by `now_us`, one status packet each, in due order.
    pub fn poll_packets(&mut self, now_us: u64) -> Vec<Vec<u8>> {
        self.check_idle(now_us);
        let mut due: Vec<(u64, usize, Vec<u8>)> = Vec::new();
        for (i, s) in self.slots.iter_mut().enumerate().filter(|(_, s)| !s.absent) {
            while let Some(t) = s.servo.next_reply_due().filter(|t| *t <= now_us) {
                if let Some(b) = s.servo.poll(now_us) {
                    due.push((t, i, b));
                }
            }
        }
        due.sort_by_key(|(t, i, _)| (*t, *i));
        let mut out = Vec::with_capacity(due.len());
        for (_, _, mut reply) in due {
            let id = reply.get(2).copied().unwrap_or(0);
            if let Some(k) = self.faults.iter().position(|(fid, _)| *fid == id) {
                let (_, fault) = self.faults.remove(k);
                match fault {
                    Fault::DropReply => continue,
                    Fault::CorruptChecksum => {
                        if let Some(c) = reply.last_mut() {
                            *c = !*c;
                        }
                    }
                }
            }
            out.push(reply);
        }
        out
    }

    fn check_idle(&mut self, now_us: u64) {
        let Some(last) = self.last_byte_us else {
            return;
        };
        if now_us.saturating_sub(last) < self.idle_gap_us {
            return;
        }
        self.last_byte_us = None;
        while let Some(ev) = self.decoder.idle() {
            self.handle(ev, last);
            while let Some(ev) = self.decoder.poll() {
                self.handle(ev, last);
            }
        }
    }

    fn byte_at(&self, offset: u64) -> Option<u8> {
        let i = offset.checked_sub(self.history_base)?;
        self.history.get(usize::try_from(i).ok()?).copied()
    }

    fn handle(&mut self, ev: Result<InstructionPacket, DecodeError>, now_us: u64) {
        match ev {
            Ok(p) => {
                for s in self.slots.iter_mut().filter(|s| !s.absent) {
                    s.servo.on_instruction(&p, now_us);
                }
                self.instructions.push(p);
            }
            Err(e) => {
                let reply = match e {
                    DecodeError::BadChecksum { .. } => Some(ErrorFlags::CHECKSUM),
                    DecodeError::UnknownInstruction { .. } | DecodeError::InvalidParams { .. } => {
                        Some(ErrorFlags::INSTRUCTION)
                    }
                    _ => None,
                };
                let span = self.decoder.raw().last_span();
                if let (Some(flags), Some(id)) = (reply, self.byte_at(span.start + 2)) {
                    if id != BROADCAST_ID {
                        for s in self.slots.iter_mut().filter(|s| !s.absent) {
                            s.servo.on_rejected_packet(id, flags, now_us);
                        }
                    }
                }
                self.decode_errors.push(e);
            }
        }
    }
}
