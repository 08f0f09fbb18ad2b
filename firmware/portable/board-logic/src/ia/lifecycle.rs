//! The match's lifecycle, as a pure state machine: boot → boards discovered → jack inserted
//! (inputs latched) → jack pulled (the match clock starts) → playing → ended. It decides
//! *when*; [`IaBoard`](super::IaBoard) does what each step means on the bus.
//!
//! Rules (decisions):
//! - **Boards ready**: the master's discovery is over and every board the
//!   [`IaConfig`](super::IaConfig) requires (the motion board, the power board) has answered
//!   and is not absent.
//! - **The jack**: a pull is the edge *inserted → removed*. A pull seen before the boards are
//!   ready is remembered: the match starts when they are, and [`Lifecycle::late_us`] says how
//!   late. A jack absent at boot must be inserted first (no edge, no start).
//! - **Inputs** (colour switch, strategy potentiometer, small/big jumper) are latched when the
//!   jack is inserted with the boards ready, and again each time the push button is pressed
//!   before the start: a team that changes the colour after inserting the jack presses the
//!   button. They are frozen from the start.
//! - **The end**: [`IaConfig::stop_ms`](super::IaConfig::stop_ms) after the start (so that the
//!   robot has stopped by the 90 s of the rules), at an emergency stop, or when a required board
//!   is lost: whichever comes first. Nothing is ordered to move after it.
use bus_protocol::Address;
use strategy::{Colour, Robot};

/// Where the match stands; each phase lights one LED ([`Leds`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Phase {
    /// Before the first pass of the main loop.
    Booting,
    /// The master is discovering the boards, or a required one has not answered.
    WaitingForBoards,
    /// Boards ready; the jack is not inserted.
    WaitingForJack,
    /// Boards ready, jack inserted, inputs latched: a pull starts the match.
    Ready,
    /// The match clock runs.
    Running,
    /// The match is over (see [`EndReason`]).
    Ended,
}

impl Phase {
    /// Its name in logs and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Booting => "booting",
            Phase::WaitingForBoards => "waiting-for-boards",
            Phase::WaitingForJack => "waiting-for-jack",
            Phase::Ready => "ready",
            Phase::Running => "running",
            Phase::Ended => "ended",
        }
    }
}

/// Why the match ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum EndReason {
    /// The match time is over.
    Time,
    /// The power board reported its emergency stop pressed (or its MOSFET open).
    Estop,
    /// A required board stopped answering.
    BoardLost(Address),
}

/// The IA board's LEDs, one per phase (bit n lit): 0 booting, 1 waiting for boards, 2 waiting
/// for the jack, 3 ready, 4 running, 5 ended; bit 6 a fault (the match ended on an e-stop or a
/// lost board); bit 7 the LED test (button 2 held).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Leds(pub u8);

impl Leds {
    /// The fault LED.
    pub const FAULT: u8 = 1 << 6;
    /// Every LED (the LED test).
    pub const ALL: u8 = 0xFF;

    /// What `phase` (ended for `why`) lights.
    pub const fn of(phase: Phase, why: Option<EndReason>) -> Leds {
        let bit = 1u8
            << match phase {
                Phase::Booting => 0,
                Phase::WaitingForBoards => 1,
                Phase::WaitingForJack => 2,
                Phase::Ready => 3,
                Phase::Running => 4,
                Phase::Ended => 5,
            };
        let fault = match why {
            Some(EndReason::Estop) | Some(EndReason::BoardLost(_)) => Leds::FAULT,
            _ => 0,
        };
        Leds(bit | fault)
    }
}

/// What the IA board's panel reads: the start jack, the colour switch, the strategy
/// potentiometer, the small/big jumper and the three buttons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Panel {
    /// The start jack is in its socket.
    pub jack_inserted: bool,
    /// The colour switch.
    pub colour: Colour,
    /// The strategy potentiometer, 12-bit ADC counts (`0..=4095`).
    pub strategy_pot: u16,
    /// The jumper: the big robot's role and footprint (else the small robot's).
    pub big_robot: bool,
    /// The push button: re-latch the inputs before the start.
    pub push_button: bool,
    /// Free button 1: send the start pose to the motion board again before the start (after
    /// the robot was put back in place by hand).
    pub button1: bool,
    /// Free button 2: the LED test, every LED lit while held.
    pub button2: bool,
}

impl Default for Panel {
    /// A panel with nothing plugged: no jack, yellow, potentiometer at 0, small robot.
    fn default() -> Self {
        Panel {
            jack_inserted: false,
            colour: Colour::Yellow,
            strategy_pot: 0,
            big_robot: false,
            push_button: false,
            button1: false,
            button2: false,
        }
    }
}

impl From<io_link::Panel> for Panel {
    /// The panel as the I/O link carries it (a QEMU board, the rig's native board).
    fn from(p: io_link::Panel) -> Panel {
        Panel {
            jack_inserted: p.jack_inserted,
            colour: if p.colour_green {
                Colour::Green
            } else {
                Colour::Yellow
            },
            strategy_pot: p.strategy_pot,
            big_robot: p.big_robot,
            push_button: p.buttons & 1 != 0,
            button1: p.buttons & 2 != 0,
            button2: p.buttons & 4 != 0,
        }
    }
}

/// Strategies the potentiometer selects.
pub const STRATEGIES: u8 = 3;
/// Half-width of the band around a boundary between two strategies in which a re-latch keeps
/// the strategy chosen before (ADC counts): a potentiometer left between two strategies gives
/// the same one at every read.
pub const POT_HYSTERESIS: u16 = 64;

/// The strategy a potentiometer reading selects: the 12-bit range cut in [`STRATEGIES`]
/// equal parts (0: 0..=1364, 1: 1365..=2729, 2: 2730..=4095; above 4095 counts as 4095). With
/// `previous`, a reading within [`POT_HYSTERESIS`] of a boundary of the previous choice keeps
/// it.
pub fn strategy_from_pot(counts: u16, previous: Option<u8>) -> u8 {
    const SPAN: u32 = 4096;
    let counts = counts.min(4095);
    let raw = (u32::from(counts) * u32::from(STRATEGIES) / SPAN) as u8;
    let Some(prev) = previous.filter(|&p| p < STRATEGIES) else {
        return raw;
    };
    let lo = (u32::from(prev) * SPAN).div_ceil(u32::from(STRATEGIES));
    let hi = (u32::from(prev + 1) * SPAN).div_ceil(u32::from(STRATEGIES));
    let c = u32::from(counts);
    let h = u32::from(POT_HYSTERESIS);
    if c + h >= lo && c < hi + h {
        prev
    } else {
        raw
    }
}

/// The inputs latched for the match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Latched {
    /// The colour played.
    pub colour: Colour,
    /// The strategy (`0..STRATEGIES`).
    pub strategy: u8,
    /// The robot's role.
    pub robot: Robot,
}

/// What a [`Lifecycle::step`] decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Step {
    /// Nothing new.
    Nothing,
    /// The phase changed to this (not the start or the end).
    Phase(Phase),
    /// The inputs were latched (again): the start pose is to be sent.
    Latched(Latched),
    /// The start pose is to be sent again (button 1).
    ResendPose,
    /// The match clock starts now.
    Start,
    /// The match ends now.
    End(EndReason),
}

/// The lifecycle's state.
#[derive(Debug, Clone)]
pub struct Lifecycle {
    phase: Phase,
    jack_was_in: bool,
    pulled_at_us: Option<u64>,
    push_was: bool,
    button1_was: bool,
    latched: Option<Latched>,
    started_at_us: Option<u64>,
    late_us: u64,
    ended: Option<(u64, EndReason)>,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Lifecycle::new()
    }
}

impl Lifecycle {
    /// At reset.
    pub const fn new() -> Lifecycle {
        Lifecycle {
            phase: Phase::Booting,
            jack_was_in: false,
            pulled_at_us: None,
            push_was: false,
            button1_was: false,
            latched: None,
            started_at_us: None,
            late_us: 0,
            ended: None,
        }
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The latched inputs.
    pub fn latched(&self) -> Option<Latched> {
        self.latched
    }

    /// When the match clock started (µs).
    pub fn started_at_us(&self) -> Option<u64> {
        self.started_at_us
    }

    /// How long after the jack's pull the match started (the boards were not ready), µs.
    pub fn late_us(&self) -> u64 {
        self.late_us
    }

    /// When and why the match ended.
    pub fn ended(&self) -> Option<(u64, EndReason)> {
        self.ended
    }

    /// The LEDs now, with the panel's LED test.
    pub fn leds(&self, panel: &Panel) -> Leds {
        if panel.button2 {
            return Leds(Leds::ALL);
        }
        Leds::of(self.phase, self.ended.map(|(_, why)| why))
    }

    /// Ends the match now for `why` (a no-op before the start or once ended).
    pub fn end(&mut self, now_us: u64, why: EndReason) -> Step {
        if self.phase != Phase::Running {
            return Step::Nothing;
        }
        self.phase = Phase::Ended;
        self.ended = Some((now_us, why));
        Step::End(why)
    }

    /// One pass at `now_us` with the panel as read now and whether the boards are ready;
    /// `stop_us` is how long after the start the match ends. Call it until it returns
    /// [`Step::Nothing`]: one pass makes one change.
    pub fn step(&mut self, now_us: u64, panel: &Panel, boards_ready: bool, stop_us: u64) -> Step {
        // Edges, remembered whatever the phase.
        let pulled = self.jack_was_in && !panel.jack_inserted;
        if pulled && self.pulled_at_us.is_none() && self.phase != Phase::Running {
            self.pulled_at_us = Some(now_us);
        }
        self.jack_was_in = panel.jack_inserted;
        let push = panel.push_button && !self.push_was;
        self.push_was = panel.push_button;
        let button1 = panel.button1 && !self.button1_was;
        self.button1_was = panel.button1;

        match self.phase {
            Phase::Booting => self.go(Phase::WaitingForBoards),
            Phase::WaitingForBoards if boards_ready => {
                if let Some(pulled_at) = self.pulled_at_us {
                    // The jack came out while the boards were not ready: start now, late.
                    self.latch(panel);
                    return self.start(now_us, pulled_at);
                }
                if panel.jack_inserted {
                    self.phase = Phase::Ready;
                    Step::Latched(self.latch(panel))
                } else {
                    self.go(Phase::WaitingForJack)
                }
            }
            Phase::WaitingForJack if panel.jack_inserted => {
                self.pulled_at_us = None;
                self.phase = Phase::Ready;
                Step::Latched(self.latch(panel))
            }
            Phase::Ready => {
                if let Some(pulled_at) = self.pulled_at_us {
                    return self.start(now_us, pulled_at);
                }
                if push {
                    return Step::Latched(self.latch(panel));
                }
                if button1 {
                    return Step::ResendPose;
                }
                Step::Nothing
            }
            Phase::Running => {
                let start = self.started_at_us.unwrap_or(now_us);
                if now_us >= start.saturating_add(stop_us) {
                    self.end(now_us, EndReason::Time)
                } else {
                    Step::Nothing
                }
            }
            _ => Step::Nothing,
        }
    }

    fn go(&mut self, phase: Phase) -> Step {
        self.phase = phase;
        Step::Phase(phase)
    }

    fn latch(&mut self, panel: &Panel) -> Latched {
        let l = Latched {
            colour: panel.colour,
            strategy: strategy_from_pot(panel.strategy_pot, self.latched.map(|l| l.strategy)),
            robot: if panel.big_robot {
                Robot::Big
            } else {
                Robot::Small
            },
        };
        self.latched = Some(l);
        l
    }

    fn start(&mut self, now_us: u64, pulled_at_us: u64) -> Step {
        self.phase = Phase::Running;
        self.started_at_us = Some(now_us);
        self.late_us = now_us.saturating_sub(pulled_at_us);
        Step::Start
    }
}
