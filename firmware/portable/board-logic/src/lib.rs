//! # Board behaviour as portable state machines
//!
//! The behaviour of the robot's boards, written once behind small traits so that the **same
//! code** runs in the RTIC firmware (QEMU and LPC1769) and natively in the hardware-in-the-loop
//! rig. `no_std`, allocation-free (`heapless`), panic-free on any input.
//!
//! ## Multi-function board ([`mf`])
//!
//! [`mf::MfBoard`] is driven by three entry points:
//!
//! - [`on_bus_byte`](mf::MfBoard::on_bus_byte) from the RS485 RX interrupt, one byte at a time,
//!   and [`check_bus_idle`](mf::MfBoard::check_bus_idle) from the periodic path, which
//!   discards a partial frame once the line has been silent for the idle timeout
//!   ([`MfConfig::bus_idle_timeout_us`](mf::MfConfig::bus_idle_timeout_us)). They return a [`BusOutput`](mf::BusOutput): the bytes to send **now** (if the
//!   byte completed a question to this board) and `question_end` (a valid frame addressed to
//!   this board itself just ended: log `rx_end` now and `tx_start` when the answer starts). This
//!   path only decodes, filters, updates targets and encodes the answer: no AX-12 or PWM I/O.
//! - [`motion_step`](mf::MfBoard::motion_step) every control period (500 Hz) with the two
//!   encoder counters: the motion cascade (`motion::Controller`), returning the two motor
//!   duties, queueing `MotionStatus` on every state change and `PoseReport` every 100 ms while
//!   moving and on arrival (rules in `mf/motion.rs`).
//! - [`poll`](mf::MfBoard::poll) from the periodic path: PWM ramps (through
//!   [`ServoPwm`](mf::ServoPwm)) and the AX-12 sequencer (through [`Ax12Port`](mf::Ax12Port)).
//!   The firmware calls it after every interrupt (a bus byte, an AX-12 byte, the 100 Hz
//!   tick), so the sequencer reacts to a servo's answer as soon as it arrives and timeouts are
//!   seen within one tick.
//!
//! ### Product rules (decisions)
//!
//! **Bus slave.**
//! - Frames whose destination is neither this board nor broadcast are ignored; so are valid
//!   frames not sent by the IA (only the IA gives orders). Broken frames (CRC, truncation,
//!   address, unknown instruction, malformed payload) are discarded silently and counted per
//!   kind in [`MfStats`](mf::MfStats); they are never answered.
//! - Broadcast orders are never answered.
//! - `Poll` addressed to this board: answered at once with up to `budget` queued reports, oldest
//!   first, each a frame to the IA, back to back in one buffer, followed by `NothingToSend` if
//!   the queue emptied before the budget was used (an empty queue answers `NothingToSend`
//!   alone). A budget of 0 counts as 1, above `MAX_POLL_BUDGET` as `MAX_POLL_BUDGET`. Reports
//!   are removed when sent (there is no acknowledgement: a corrupted answer loses them). The
//!   whole answer is at most `MAX_FRAME` (128) bytes: reports that do not fit stay queued for
//!   the next poll (8 `ServoStatus` + `NothingToSend` = 112 bytes always fit).
//! - The report queue holds 16 reports; when full, new reports are dropped and counted
//!   (`reports_dropped`).
//! - `MoveServos` addressed to this board is answered at once with `Ack`, or `Nack` (see below);
//!   the motion orders (`Goto`, `RotateTo`, `MoveStraight`, `Stop`, `SetPose`, the limits and
//!   gains) go to the motion part (`mf/motion.rs`, rules there); any other IA→MF order
//!   addressed to this board is answered `Nack NotSupported`.
//!
//! **MoveServos** (the seed's `Deplacement_Servo`).
//! - Only entries with `id / 10 ==` this board's address are used; all servos of one message
//!   arrive together `time_ms` after the end of the frame.
//! - An entry for a servo the [`MfConfig`](mf::MfConfig) says is not fitted, or with a value out
//!   of range (PWM destination outside `pwm_min..=pwm_max`, default 5000..=25000; AX-12
//!   destination or torque above 1023), is **not executed**; the other entries are. The refusal
//!   is reported as `Nack { instruction: MoveServos, error }` (`InvalidServo` takes precedence
//!   over `OutOfRange`): answered at once for a unicast order, queued for the next `Poll` for a
//!   broadcast one. (The protocol has no per-servo "not fitted" fault; see the report.)
//! - **A new move of a servo replaces the previous one**: a PWM ramp restarts from the pulse
//!   interpolated at the new frame's arrival, toward the new destination, over the new time;
//!   an AX-12 re-reads its present position and gets a new WRITE (an in-flight transaction of
//!   the old move completes first). Servos not named in the new message keep their move.
//!
//! **PWM servos** (local 0-5 = output channel).
//! - Destination = pulse width in 0.1 µs (the seed's 12546 = 1254.6 µs). Torque is ignored.
//! - Linear ramp from the current pulse to the destination between the frame's arrival `t0` and
//!   `t0 + time_ms`. During the ramp the output is updated once per servo frame
//!   (`pwm_update_us`, default 20 ms: a hobby servo samples its pulse once per frame), and at
//!   the first `poll` after the start and after the end; `set_pulse` is called only when the
//!   value changes. An output stays off until its first move; the first ramp starts from
//!   `pwm_start_pulse` (default 15000 = 1.5 ms, centre), as the servo's position is unknown.
//!   `time_ms = 0` jumps at the next poll.
//!
//! **AX-12** (local 6-9 = Dynamixel ID), sequenced from `poll` by a non-blocking state machine
//! (one transaction in flight on the half-duplex bus, never a busy wait):
//! 1. READ Present Position (address 36, 2 bytes) of every AX-12 of the message, one after the
//!    other;
//! 2. then, back to back, one WRITE at Goal Position (address 30) per servo: `[goal u16, moving
//!    speed u16, torque limit u16]` (6 bytes, little-endian); **torque 0 means "leave the torque
//!    limit as it is"**: WRITE 4 bytes `[goal, speed]`. The moving speed is
//!    [`dynamixel::moving_speed_for`] (the seed's `AX12_Calculate_speed`, rounded up, never
//!    0 = "no speed control") of the distance from the position read to the goal and the time
//!    **remaining** until the message's deadline at the moment the WRITE is built (so the
//!    time spent sequencing is not added to the move).
//! 3. Every status packet is checked: ID, checksum, length, error bits. A timeout
//!    (`ax12_status_timeout_us`, default 3 ms, measured from the send, detected at the next
//!    `poll`), a bad checksum, a malformed packet, a wrong ID or the servo's own CHECKSUM error
//!    bit cause a retry of the same packet (`ax12_retries`, default 2, i.e. 3 attempts); after
//!    the last one a `ServoStatus { servo: global id, fault, device_error, position: last known
//!    }` is queued for the IA (`NoResponse`, `BadChecksum` or `BadPacket`). Other error bits
//!    (voltage, angle, overheating, range, overload, instruction) are not retried: a
//!    `DeviceError` report with the bits is queued at once and the move of that servo is
//!    abandoned. After a failure the next success queues `ServoStatus { fault: Ok }`
//!    (recovery).
//! 4. Status return level 2 (the AX-12 default: every instruction is answered) is assumed.
//!    Bytes received while no answer is expected are discarded and counted. The port must not
//!    return the board's own echo.
//!
//! Each `poll` runs the sequencer until it has to wait for the servo; the firmware polls on
//! every received AX-12 byte, so a transaction costs about one servo answer (its return delay
//! plus the packet) and four AX-12s are written within a few ms of each other (the budget is
//! 20 ms).
//!
//! ## Power board ([`power`])
//!
//! [`power::PowerBoard`]: the battery through its divider and calibration (one place:
//! [`power::BatteryConfig`]), the low-battery alarm with hysteresis, the emergency stop (a press
//! opens the MOSFET in the same call and latches until the IA asks again) and the bus slave at
//! `0x10` (`BatteryReport` at changes and every 100 ms, `SetPower` refused `Busy` while the
//! e-stop is pressed). Rules in the module.
//!
//! ## Bus slave ([`slave`])
//!
//! What every slave board shares: the receiver ([`slave::SlaveRx`]: decode, count what is
//! broken, keep the IA's frames for this board), the report queue a `Poll` empties
//! ([`slave::ReportQueue`]) and its answer. The MF and power boards each hold one.
//!
//! ## Bus master ([`master`])
//!
//! [`master::Master`] is the IA board's side of the bus, shared by the IA firmware and the
//! rig's emulated IA. It is driven by [`on_byte`](master::Master::on_byte) (every received
//! byte, with its arrival time) and [`poll`](master::Master::poll) (often; at the latest at
//! [`next_deadline_us`](master::Master::next_deadline_us)); it sends and reports through a
//! [`MasterIo`](master::MasterIo) (the bus line, and [`MasterEvent`](master::MasterEvent)s
//! for a log or a record). Times are µs on the caller's clock, as for the MF board.
//!
//! ### Product rules (decisions)
//!
//! - **Roster.** The master watches up to 16 addresses, in polling order: **expected**
//!   boards (the rig's list) and **scanned** addresses (the IA firmware scans the MF range
//!   1..=15 and the power board: the MF addresses come from their own switches).
//! - **Discovery** first: every watched address is polled in turn (window
//!   `discovery_window_us`; the boards found keep being polled) until each has answered once
//!   or `discovery_us` has passed since the first `poll`. Expected boards still silent then are reported **absent**; scanned
//!   addresses that never answered are left aside.
//! - **Cycles** of `cycle_us` (the protocol's 10 ms) on a fixed grid from the end of
//!   discovery: every board that has answered once, and every expected board, is polled in
//!   turn with `Poll { budget }` (the protocol's 8), each poll as soon as the previous
//!   exchange is over and the bus has been silent for the inter-frame silence (50 µs at
//!   1 Mbaud); then the bus stays silent until the next cycle. A cycle that overruns starts
//!   the next at once; wholly missed cycles are skipped. Every `probe_every_cycles` cycles one
//!   never-seen scanned address is also polled (in turn), so a board booted late is found.
//! - **Answer window.** The answer must start within `answer_window_us` (1 ms) of the
//!   question's end on the wire (send time + its wire time; a byte is seen at its end, one
//!   character after its start). A poll's answer ends with `NothingToSend` or when the
//!   budget is used; an order's with its first frame; an answer that stops short ends after
//!   the window of silence. Frames of the answer other than `NothingToSend` are handed to
//!   the owner (`Received`). The latency reported is question end → answer start.
//! - **Timeouts and presence.** No valid frame from the addressee by then (nothing, or only
//!   broken frames) is a timeout; the next board is polled at once and the board is retried
//!   at the next cycle. After `absent_after` (3) timeouts in a row a present board is
//!   reported **absent**; it is still polled once per cycle and reported **back** when it
//!   answers again. Any answer resets the count.
//! - **Orders** are queued by the owner (typed frames, or raw bytes for fault injection) and
//!   sent only between exchanges, after the silence, before the next poll. An order to one
//!   board (a valid unicast frame) opens an exchange closed by its answer (`Ack`/`Nack` or
//!   data); a broadcast, or bytes that are not one valid frame, are not answered.
//! - **Broken and stray frames.** Broken frames are reported (`BadFrame`) and discarded; the
//!   decoder resynchronises, so a good answer after garbage still counts. A valid frame
//!   nobody asked for (outside an exchange, from another board) is reported `Stray` and
//!   discarded; the master's own frames heard back (local echo) are ignored.
#![no_std]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod ia;
pub mod master;
pub mod mf;
pub mod power;
pub mod slave;

#[cfg(test)]
mod motion_tests;
#[cfg(test)]
mod test_util;
#[cfg(test)]
mod tests;
