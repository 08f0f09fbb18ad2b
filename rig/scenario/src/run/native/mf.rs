//! A native MF board (see [`super`] for what every native board does): the MF firmware's own
//! state machine (`board_logic::mf::MfBoard`) with
//! - the 1 kHz tick: `check_bus_idle` and `poll` (PWM ramps, the AX-12 sequencer), and every
//!   `motion::Config::period_s` with encoder counts a motion step, as the image's idle loop;
//!   the AX-12 answers are taken as they arrive, as the image's aux interrupt wakes it;
//! - the I/O link: its PWM outputs and motor duties when they change, the rig's `Encoders`
//!   read back.
use std::collections::VecDeque;

use board_logic::mf::{duty_units, Ax12Port, MfBoard, MfConfig, ServoPwm};
use bus_protocol::Address;
use io_link::{BoardKind, FromBoard, ToBoard, PWM_CHANNELS};
use run_format::report::ClockFigures;

use super::{Native, Shell, Tx, TICK_NS};
use crate::run::board::note_delivery;
use crate::run::qemu_line::{lock, Queue};

/// The AX-12 bus during one call into the board's logic.
struct Ax12Side<'a> {
    now_ns: u64,
    line: &'a Queue,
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
    shell: Shell,
    board: MfBoard,
    next_tick_ns: u64,
    step_ns: u64,
    next_step_ns: u64,
    ax12_tx: Tx,
    ax12_rx: VecDeque<u8>,
    encoders: Option<(i32, i32)>,
    pulses: [u16; PWM_CHANNELS],
    pulses_changed: bool,
    motors: (i16, i16),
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
            shell: Shell::new(
                name,
                BoardKind::MultiFunction,
                address,
                answer_delay_ns,
                bus_baud,
                aux_baud,
            ),
            board: MfBoard::new(mf, MfConfig::DEFAULT),
            next_tick_ns: TICK_NS,
            step_ns,
            next_step_ns: 0,
            ax12_tx: Tx::new(aux_baud),
            ax12_rx: VecDeque::new(),
            encoders: None,
            pulses: [0; PWM_CHANNELS],
            pulses_changed: false,
            motors: (0, 0),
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
            line: &self.shell.lines[1],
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
            self.shell.link_send(now_ns, &FromBoard::Pwm { pulses });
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
            self.shell.link_send(
                now_ns,
                &FromBoard::Motors {
                    left: motors.0,
                    right: motors.1,
                },
            );
        }
    }
}

impl Native for NativeMf {
    fn shell(&self) -> &Shell {
        &self.shell
    }

    fn shell_mut(&mut self) -> &mut Shell {
        &mut self.shell
    }

    fn deliver(&mut self, figures: &mut ClockFigures) {
        let now = self.shell.now_ns;
        let board = &mut self.board;
        self.shell
            .deliver_bus(figures, |byte, t_us| board.on_bus_byte(byte, t_us).answer);
        let ax12 = std::mem::take(&mut lock(&self.shell.lines[1]).rx);
        let servos_answered = !ax12.is_empty();
        note_delivery(figures, now, &ax12);
        self.ax12_rx.extend(ax12.into_iter().map(|(b, _)| b));
        for (msg, _) in self.shell.deliver_link(figures) {
            if let ToBoard::Encoders { left, right } = msg {
                self.encoders = Some((left, right));
            }
        }
        if servos_answered {
            // The aux interrupt wakes the idle loop: the sequencer takes the answer at once.
            self.idle_pass(now);
        }
    }

    fn next_event(&self) -> u64 {
        self.next_tick_ns.min(self.next_step_ns)
    }

    fn run_to(&mut self, t_ns: u64) {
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
    }
}
