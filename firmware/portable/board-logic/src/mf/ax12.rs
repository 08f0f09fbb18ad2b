//! The AX-12 sequencer: a non-blocking state machine with one transaction in flight on the
//! half-duplex Dynamixel bus (READ present positions, then WRITE goals), retries and reports.

use bus_protocol::{GlobalServoId, LocalServo, ServoFault, ServoStatus};
use dynamixel::{addr, ErrorFlags, InstructionPacket, StatusPacket};
use heapless::Vec;

use super::{Ax12Port, MfBoard, Report, AX12_FIRST_ID};

/// Largest AX-12 instruction packet this board sends (WRITE of 6 data bytes = 13 bytes).
const AX12_PACKET_MAX: usize = 16;
/// Upper bound of AX-12 state-machine steps per `poll` (each step completes, retries or
/// starts one transaction), so `poll` always returns quickly even with a misbehaving port.
const AX12_STEPS_PER_POLL: usize = 64;
/// Upper bound of bytes drained from the AX-12 port per step.
const AX12_BYTES_PER_STEP: usize = 2 * dynamixel::MAX_PACKET;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SlotState {
    Idle,
    NeedRead,
    NeedWrite,
}

/// Pending work of one AX-12.
#[derive(Debug, Clone, Copy)]
pub(super) struct Ax12Slot {
    pub(super) state: SlotState,
    pub(super) goal: u16,
    /// 0 = leave the torque limit unchanged.
    pub(super) torque: u16,
    pub(super) deadline_us: u64,
    pub(super) present: Option<u16>,
    /// Bumped by every new move order of this servo.
    pub(super) generation: u32,
    /// A failure was reported and no success since (a recovery report is due).
    pub(super) faulty: bool,
}

impl Ax12Slot {
    pub(super) const fn new() -> Self {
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
pub(super) enum TxnKind {
    Read,
    Write,
}

/// The AX-12 transaction in flight.
#[derive(Debug, Clone)]
pub(super) struct Txn {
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
pub(super) struct Failure {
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

impl MfBoard {
    pub(super) fn run_ax12(&mut self, now_us: u64, port: &mut impl Ax12Port) {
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
        if let Ok(servo) = GlobalServoId::from_parts(self.rx.address(), local) {
            self.queue(Report::Servo(ServoStatus {
                servo,
                fault,
                device_error,
                position,
            }));
        }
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
