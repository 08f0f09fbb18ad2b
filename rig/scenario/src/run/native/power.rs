//! A native power board (see [`super`] for what every native board does): the power
//! firmware's own state machine (`board_logic::power::PowerBoard`) with, as its image,
//! - the I/O link: after the straps its outputs (MOSFET, alarm) once, then at each change;
//!   the rig's `Estop` taken when its frame ends, as the image's inputs interrupt does, the
//!   MOSFET frame sent the declared answer delay after it (the image's reaction time, which a
//!   native board cannot count, like its bus answers); `BatteryAdc` readings likewise;
//! - the idle loop's pass (`tick`: the bus idle check, the periodic report) after every
//!   interrupt, as the image's loop wakes after each: every bus byte and link message, and the
//!   1 kHz tick from boot on.
use board_logic::power::{PowerBoard, PowerConfig, PowerOutputs};
use io_link::{BoardKind, FromBoard, ToBoard};
use run_format::report::ClockFigures;

use super::{Native, Shell, TICK_NS};

/// A native power board.
pub struct NativePower {
    shell: Shell,
    board: PowerBoard,
    next_tick_ns: u64,
    /// It has its straps (booted): from then on it drives its outputs.
    booted: bool,
    /// What the link last said the board drives.
    driven: Option<PowerOutputs>,
}

impl NativePower {
    /// The power board (its address is fixed: the spec checked it), answering and reacting
    /// `answer_delay_ns` after each cause; its bus at `bus_baud`, its link at `aux_baud`.
    pub fn new(name: &str, answer_delay_ns: u64, bus_baud: u32, aux_baud: u32) -> NativePower {
        NativePower {
            shell: Shell::new(
                name,
                BoardKind::Power,
                bus_protocol::Address::POWER.raw(),
                answer_delay_ns,
                bus_baud,
                aux_baud,
            ),
            board: PowerBoard::new(PowerConfig::DEFAULT),
            next_tick_ns: 0,
            booted: false,
            driven: None,
        }
    }

    /// Sends the outputs at `at_ns` if they changed since the last time (once booted: the
    /// first time after the straps, as the image does after its boot line).
    fn drive(&mut self, at_ns: u64) {
        let out = self.board.outputs();
        if self.booted && self.driven != Some(out) {
            self.driven = Some(out);
            self.shell.link_send(
                at_ns,
                &FromBoard::Power {
                    mosfet_on: out.mosfet_on,
                    low_battery: out.low_battery,
                },
            );
        }
    }
}

impl Native for NativePower {
    fn shell(&self) -> &Shell {
        &self.shell
    }

    fn shell_mut(&mut self) -> &mut Shell {
        &mut self.shell
    }

    fn deliver(&mut self, figures: &mut ClockFigures) {
        let board = &mut self.board;
        self.shell.deliver_bus(figures, |byte, t_us| {
            let answer = board.on_bus_byte(byte, t_us).answer;
            // The idle loop's pass after the interrupt.
            let _ = board.tick(t_us);
            answer
        });
        let delay = self.shell.answer_delay_ns;
        for (msg, end_ns) in self.shell.deliver_link(figures) {
            let t_us = end_ns / 1000;
            match msg {
                ToBoard::Straps(_) => {
                    self.booted = true;
                    self.drive(end_ns + delay);
                }
                ToBoard::Estop { pressed } => {
                    self.board.on_estop(pressed, t_us);
                    self.drive(end_ns + delay);
                }
                ToBoard::BatteryAdc { counts } => {
                    self.board.on_battery_adc(counts, t_us);
                    self.drive(end_ns + delay);
                }
                _ => {}
            }
            let _ = self.board.tick(t_us);
            self.drive(end_ns + delay);
        }
    }

    fn next_event(&self) -> u64 {
        self.next_tick_ns
    }

    fn run_to(&mut self, t_ns: u64) {
        while self.next_tick_ns <= t_ns {
            let t = self.next_tick_ns;
            // A frame completed by the idle check came too late to be answered.
            let _ = self.board.tick(t / 1000);
            self.drive(t);
            self.next_tick_ns += TICK_NS;
        }
    }
}
