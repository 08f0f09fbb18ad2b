//! A native MF board as a [`Board`] of the lockstep: the MF firmware's own state machine
//! (`board_logic::mf::MfBoard`, what the image's interrupts and idle loop drive) run on the
//! rig's virtual clock, no QEMU. It speaks on the same three lines as the QEMU image, so the
//! world around it (the bus, the AX-12 servos, the I/O link to the plant and the chassis) is
//! the same:
//! - the bus: each byte is handed to `on_bus_byte` at the end of its stop bit; an answer goes
//!   on the wire the declared `answer_delay_ns` after the question's end (the image's own
//!   processing time, which a native board cannot count);
//! - the 1 kHz tick: `check_bus_idle` and `poll` (PWM ramps, the AX-12 sequencer), and every
//!   `motion::Config::period_s` with encoder counts a motion step, as the image's idle loop;
//!   the AX-12 answers are taken as they arrive, as the image's aux interrupt wakes it;
//! - the I/O link: `Hello` at boot, its PWM outputs and motor duties when they change, the
//!   rig's `Encoders` read back.
//!
//! It keeps no log (no defmt): the report has no firmware figures for it.
use std::collections::VecDeque;
use std::time::Duration;

use board_logic::mf::{duty_units, Ax12Port, MfBoard, MfConfig, ServoPwm};
use bus_protocol::Address;
use io_link::{BoardKind, FromBoard, ToBoard, PWM_CHANNELS};
use rig_qemu::LogLine;
use run_format::report::{ClockFigures, Fate};

use super::board::{note_delivery, Board, Lines};
use super::qemu_line::lock;

/// The image's tick: its idle loop runs at least this often (ns).
const TICK_NS: u64 = 1_000_000;

/// One UART's transmit side: bytes go out back to back from when it is free.
struct Tx {
    char_ns: u64,
    free_ns: u64,
}

impl Tx {
    fn new(baud: u32) -> Tx {
        Tx {
            char_ns: bus_protocol::LineConfig::with_baud(baud).char_time_ns(),
            free_ns: 0,
        }
    }

    /// Stamps `bytes` from `at_ns` (or when the UART is free) onto `line`'s queue.
    fn send(&mut self, line: &super::qemu_line::Queue, at_ns: u64, bytes: &[u8]) {
        let mut q = lock(line);
        let mut t = at_ns.max(self.free_ns);
        for &b in bytes {
            q.tx.push_back((t, b));
            t += self.char_ns;
        }
        self.free_ns = t;
    }
}

/// The AX-12 bus during one call into the board's logic.
struct Ax12Side<'a> {
    now_ns: u64,
    line: &'a super::qemu_line::Queue,
    tx: &'a mut Tx,
    rx: &'a mut VecDeque<u8>,
}

impl Ax12Port for Ax12Side<'_> {
    fn send(&mut self, bytes: &[u8]) {
        self.tx.send(self.line, self.now_ns, bytes);
    }

    fn recv(&mut self) -> Option<u8> {
        self.rx.pop_front()
    }
}

/// The six PWM outputs; a change goes over the I/O link after the pass.
struct PwmSide<'a> {
    pulses: &'a mut [u16; PWM_CHANNELS],
    changed: &'a mut bool,
}

impl ServoPwm for PwmSide<'_> {
    fn set_pulse(&mut self, channel: u8, pulse_tenth_us: u16) {
        if let Some(p) = self.pulses.get_mut(usize::from(channel)) {
            if *p != pulse_tenth_us {
                *p = pulse_tenth_us;
                *self.changed = true;
            }
        }
    }
}

/// A native MF board.
pub struct NativeMf {
    name: String,
    address: u8,
    lines: Lines,
    board: MfBoard,
    answer_delay_ns: u64,
    now_ns: u64,
    next_tick_ns: u64,
    step_ns: u64,
    next_step_ns: u64,
    bus_tx: Tx,
    ax12_tx: Tx,
    link_tx: Tx,
    ax12_rx: VecDeque<u8>,
    link_rx: io_link::Decoder<ToBoard>,
    encoders: Option<(i32, i32)>,
    pulses: [u16; PWM_CHANNELS],
    pulses_changed: bool,
    motors: (i16, i16),
    said_hello: bool,
}

impl NativeMf {
    /// The MF board at `address` (1..=15: the spec checked it), answering `answer_delay_ns`
    /// after each question; its bus at `bus_baud`, its AX-12 bus and link at `aux_baud`.
    pub fn new(
        name: &str,
        address: u8,
        answer_delay_ns: u64,
        bus_baud: u32,
        aux_baud: u32,
    ) -> NativeMf {
        let mf = Address::multi_function(address).unwrap_or(Address::IA);
        let step_ns = (motion::Config::DEFAULT.period_s as f64 * 1e9).round() as u64;
        NativeMf {
            name: name.to_string(),
            address,
            lines: Default::default(),
            board: MfBoard::new(mf, MfConfig::DEFAULT),
            answer_delay_ns,
            now_ns: 0,
            next_tick_ns: TICK_NS,
            step_ns,
            next_step_ns: 0,
            bus_tx: Tx::new(bus_baud),
            ax12_tx: Tx::new(aux_baud),
            link_tx: Tx::new(aux_baud),
            ax12_rx: VecDeque::new(),
            link_rx: io_link::Decoder::new(),
            encoders: None,
            pulses: [0; PWM_CHANNELS],
            pulses_changed: false,
            motors: (0, 0),
            said_hello: false,
        }
    }

    fn link_send(&mut self, at_ns: u64, msg: &FromBoard) {
        let mut buf = [0u8; io_link::MAX_FRAME];
        match io_link::encode(msg, &mut buf) {
            Ok(frame) => self.link_tx.send(&self.lines[2], at_ns, frame),
            Err(e) => tracing::warn!(board = %self.name, "I/O link: {e}"),
        }
    }

    /// The image's idle-loop pass at `now_ns`: the idle-line check, PWM ramps and the AX-12
    /// sequencer, the PWM outputs if they changed.
    fn idle_pass(&mut self, now_ns: u64) {
        let now_us = now_ns / 1000;
        // A frame completed by the idle check came too late to be answered (as on the board).
        let _ = self.board.check_bus_idle(now_us);
        let mut ax12 = Ax12Side {
            now_ns,
            line: &self.lines[1],
            tx: &mut self.ax12_tx,
            rx: &mut self.ax12_rx,
        };
        let mut pwm = PwmSide {
            pulses: &mut self.pulses,
            changed: &mut self.pulses_changed,
        };
        self.board.poll(now_us, &mut pwm, &mut ax12);
        if std::mem::take(&mut self.pulses_changed) {
            let pulses = self.pulses;
            self.link_send(now_ns, &FromBoard::Pwm { pulses });
        }
    }

    /// A motion control step at `now_ns`, when the rig has sent encoder counts.
    fn motion_step(&mut self, now_ns: u64) {
        let Some((left, right)) = self.encoders else {
            return;
        };
        let d = self.board.motion_step(now_ns / 1000, left, right);
        let motors = (duty_units(d.left), duty_units(d.right));
        if motors != self.motors {
            self.motors = motors;
            self.link_send(
                now_ns,
                &FromBoard::Motors {
                    left: motors.0,
                    right: motors.1,
                },
            );
        }
    }
}

impl Board for NativeMf {
    fn name(&self) -> &str {
        &self.name
    }

    fn address(&self) -> u8 {
        self.address
    }

    fn lines(&self) -> &Lines {
        &self.lines
    }

    fn collect_tx(&mut self) {
        // Everything it sends is stamped onto its lines when it decides it (in `deliver` and
        // `grant`); only the boot `Hello` is left.
        if !self.said_hello {
            self.said_hello = true;
            self.link_send(
                self.now_ns,
                &FromBoard::Hello {
                    kind: BoardKind::MultiFunction,
                },
            );
        }
    }

    fn deliver(&mut self, figures: &mut ClockFigures) {
        let now = self.now_ns;
        let bus = std::mem::take(&mut lock(&self.lines[0]).rx);
        note_delivery(figures, now, &bus);
        for (byte, end_ns) in bus {
            let out = self.board.on_bus_byte(byte, end_ns / 1000);
            if let Some(answer) = out.answer {
                self.bus_tx
                    .send(&self.lines[0], end_ns + self.answer_delay_ns, &answer);
            }
        }
        let ax12 = std::mem::take(&mut lock(&self.lines[1]).rx);
        let servos_answered = !ax12.is_empty();
        note_delivery(figures, now, &ax12);
        self.ax12_rx.extend(ax12.into_iter().map(|(b, _)| b));
        let link = std::mem::take(&mut lock(&self.lines[2]).rx);
        note_delivery(figures, now, &link);
        for (byte, _) in link {
            match self.link_rx.push(byte) {
                Some(Ok(ToBoard::Encoders { left, right })) => self.encoders = Some((left, right)),
                Some(Ok(_)) => {}
                Some(Err(e)) => tracing::warn!(board = %self.name, "I/O link: {e}"),
                None => {}
            }
        }
        if servos_answered {
            // The aux interrupt wakes the idle loop: the sequencer takes the answer at once.
            self.idle_pass(now);
        }
    }

    fn grant(&mut self, t_ns: u64) {
        // The idle loop's passes and the motion steps due up to `t_ns`, in time order.
        loop {
            let next = self.next_tick_ns.min(self.next_step_ns);
            if next > t_ns {
                break;
            }
            if next == self.next_step_ns {
                self.motion_step(next);
                self.next_step_ns += self.step_ns;
            }
            if next == self.next_tick_ns {
                self.idle_pass(next);
                self.next_tick_ns += TICK_NS;
            }
        }
        self.now_ns = t_ns;
    }

    fn wait(&mut self, _stuck_after: Duration) -> Result<(), Fate> {
        // It ran to its grant inside `grant`.
        Ok(())
    }

    fn count(&mut self, _figures: &mut ClockFigures) {}

    fn finish(self: Box<Self>) -> Option<Vec<LogLine>> {
        None
    }
}
