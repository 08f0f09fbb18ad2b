//! The IA board: the robot's brain. [`IaBoard`] is what the IA image runs (under QEMU and on
//! the LPC1769) and what the rig's native IA board runs: the bus master
//! ([`crate::master::Master`]), the match's [`lifecycle`], and, during the match, the
//! strategy (`strategy::Strategy`: the action table, the selection by A* cost, points and
//! priority, the step machine) with its path finding (`pathfinding`: A* on the 50 mm grid,
//! the seed's simplification, the 100 ms re-planning) ticked every
//! [`IaConfig::tick_ms`].
//!
//! Entry points, as the image drives them:
//! - [`on_byte`](IaBoard::on_byte) for each bus byte (its arrival time);
//! - [`set_panel`](IaBoard::set_panel) when the panel's inputs change (jack, colour,
//!   potentiometer, jumper, buttons) and [`set_opponents`](IaBoard::set_opponents) when the
//!   beacon gives the opponents' positions;
//! - [`poll`](IaBoard::poll) continuously (and at [`next_deadline_us`](IaBoard::next_deadline_us)):
//!   the master's schedule, the lifecycle, the strategy's tick when due and the bus free.
//!
//! What it tells the boards (rules):
//! - inputs latched (jack inserted, boards ready; again at the push button): `SetPose` of the
//!   colour's start pose to the motion board (button 1 sends it again), and `SetPower on` to
//!   the power board (a stop latched while setting up is cleared: pressed now, it is refused
//!   and the match ends at its start);
//! - the start: `MatchStart` (broadcast, colour and 90 s);
//! - each tick: the strategy's orders (`Goto` and `Stop` to the motion board, `MoveServos`
//!   broadcast);
//! - the end (time, e-stop, a required board lost): `Stop` and `MatchEnd`, both broadcast, and
//!   no order after them. An e-stop is what the power board reports (`BatteryReport` with the
//!   button pressed or the MOSFET open during the match); a lost board is one the master
//!   reports absent.
//!
//! The strategy knows the robot's pose only from the motion board's `PoseReport`s (its
//! odometry), never from the rig.
use bus_protocol::{
    Address, Frame, Goto, MatchEnd, MatchStart, Message, MotionState, SetPose, Stop, TeamColor,
};
use heapless::Vec;
use pathfinding::{table2015, Circle, Map, Planner50, Point, Resolution, MAX_OPPONENTS};
use strategy::{game2015, Colour, Config, Event, Order, Robot, Strategy, Weights};

use crate::master::{Master, MasterConfig, MasterEvent, MasterIo, OrderError, Presence};

pub mod lifecycle;
pub mod log;
#[cfg(test)]
mod tests;

pub use lifecycle::{EndReason, Latched, Leds, Lifecycle, Panel, Phase, Step};

/// The big robot's radius (its footprint on the map), mm.
pub const BIG_RADIUS_MM: i32 = 150;
/// The small robot's radius, mm.
pub const SMALL_RADIUS_MM: i32 = 100;

/// The strategies the potentiometer selects ([`lifecycle::strategy_from_pot`]): the
/// selection's weights (value = A* cost in mm × `k_distance` + points × `k_points` + priority
/// × `k_priority`). 0 balanced (the seed's), 1 nearest first, 2 points first.
pub const STRATEGY_WEIGHTS: [Weights; lifecycle::STRATEGIES as usize] = [
    Weights {
        k_distance: -1,
        k_points: 100,
        k_priority: 200,
    },
    Weights {
        k_distance: -4,
        k_points: 100,
        k_priority: 100,
    },
    Weights {
        k_distance: -1,
        k_points: 400,
        k_priority: 50,
    },
];

/// The IA board's settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct IaConfig {
    /// The bus master's.
    pub master: MasterConfig,
    /// The board that drives the wheels (required).
    pub motion_board: Address,
    /// The power board, if the robot has one (then required).
    pub power_board: Option<Address>,
    /// The match ends this long after the start, ms: before the rules' 90 s, so that the robot
    /// has stopped by then.
    pub stop_ms: u32,
    /// The strategy's period, ms (the seed's 100 ms re-planning).
    pub tick_ms: u32,
    /// An opponent's radius on the map, mm.
    pub opponent_radius_mm: i32,
}

impl IaConfig {
    /// The robot as built: motion on MF 1, the power board at 0x10; the match stops 500 ms
    /// before the 90 s (the motion board's deceleration from full speed takes less); 100 ms
    /// ticks; opponents of 150 mm radius.
    pub const DEFAULT: IaConfig = IaConfig {
        master: MasterConfig::DEFAULT,
        motion_board: match Address::multi_function(1) {
            Ok(a) => a,
            Err(_) => Address::IA,
        },
        power_board: Some(Address::POWER),
        stop_ms: strategy::MATCH_MS - 500,
        tick_ms: 100,
        opponent_radius_mm: 150,
    };
}

impl Default for IaConfig {
    fn default() -> Self {
        IaConfig::DEFAULT
    }
}

/// What happened in the match, for the image's log and the rig's report. The bus master's own
/// events go to [`MasterIo::event`] as before.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MatchEvent {
    /// The lifecycle's phase changed.
    Phase(Phase),
    /// The inputs were latched.
    Latched(Latched),
    /// The start pose was sent to the motion board (mm, mrad).
    PoseSent {
        /// X, mm.
        x_mm: i16,
        /// Y, mm.
        y_mm: i16,
        /// Heading, mrad.
        theta_mrad: i16,
    },
    /// The match clock started, this long after the jack's pull (boards not ready), µs.
    Started {
        /// µs.
        late_us: u64,
    },
    /// The strategy's log (actions selected, steps done, interruptions, scores).
    Action(Event),
    /// An order could not be queued (the bus is saturated): it is lost.
    OrderLost(OrderError),
    /// A board refused an order (`Nack`): the IA goes on (the strategy's step is not
    /// undone), the log says so.
    Refused {
        /// The board.
        from: Address,
        /// The refused instruction's code.
        instruction: u8,
        /// Why.
        error: bus_protocol::NackCode,
    },
    /// The match is over.
    Ended {
        /// Why.
        why: EndReason,
        /// The points the strategy believes it scored (a cross-check of the rig's referee).
        score: u16,
    },
}

/// The name of action `i` of the strategy's table (`?` past its end).
pub fn action_name(i: u8) -> &'static str {
    game2015::ACTIONS
        .get(usize::from(i))
        .map_or("?", |a| a.name)
}

/// The IA board's I/O: the bus master's (bytes out, master events) and the match's events.
pub trait IaIo: MasterIo {
    /// Something happened in the match at `at_us`.
    fn match_event(&mut self, at_us: u64, event: MatchEvent);
}

/// The match being played: built when the inputs are latched.
struct Play {
    strategy: Strategy,
    map: Map,
    start: SetPose,
}

/// The IA board's whole behaviour.
pub struct IaBoard {
    config: IaConfig,
    master: Master,
    life: Lifecycle,
    panel: Panel,
    play: Option<Play>,
    /// The pose the motion board last reported (its odometry).
    pose: Point,
    motion: MotionState,
    /// The power board's last report had its e-stop pressed or its MOSFET open.
    estop: bool,
    /// A required board the master reported absent, not back since.
    lost: Option<Address>,
    opponents: Vec<Point, MAX_OPPONENTS>,
    next_tick_us: u64,
    ticks: u32,
}

impl IaBoard {
    /// At reset: the master scanning every address; the panel as nothing plugged until
    /// [`set_panel`](Self::set_panel).
    pub fn new(config: IaConfig) -> IaBoard {
        IaBoard {
            config,
            master: Master::scanning_all(config.master),
            life: Lifecycle::new(),
            panel: Panel::default(),
            play: None,
            pose: Point::new(0, 0),
            motion: MotionState::Idle,
            estop: false,
            lost: None,
            opponents: Vec::new(),
            next_tick_us: 0,
            ticks: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &IaConfig {
        &self.config
    }

    /// The bus master.
    pub fn master(&self) -> &Master {
        &self.master
    }

    /// The lifecycle (phase, latched inputs, start and end).
    pub fn lifecycle(&self) -> &Lifecycle {
        &self.life
    }

    /// The LEDs now.
    pub fn leds(&self) -> Leds {
        self.life.leds(&self.panel)
    }

    /// The strategy, once the inputs are latched.
    pub fn strategy(&self) -> Option<&Strategy> {
        self.play.as_ref().map(|p| &p.strategy)
    }

    /// The name of action `i` of the table.
    pub fn action_name(&self, i: u8) -> &'static str {
        action_name(i)
    }

    /// The pose the motion board last reported.
    pub fn pose(&self) -> Point {
        self.pose
    }

    /// The motion board's last reported state.
    pub fn motion_state(&self) -> MotionState {
        self.motion
    }

    /// Strategy ticks run so far.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }

    /// The panel as read now.
    pub fn set_panel(&mut self, panel: Panel) {
        self.panel = panel;
    }

    /// The opponents' positions as the beacon gives them (at most [`MAX_OPPONENTS`]; more are
    /// ignored).
    pub fn set_opponents(&mut self, opponents: &[Point]) {
        self.opponents.clear();
        for &p in opponents.iter().take(MAX_OPPONENTS) {
            let _ = self.opponents.push(p);
        }
    }

    /// A bus byte that arrived at `at_us`.
    pub fn on_byte(&mut self, byte: u8, at_us: u64, io: &mut impl IaIo) {
        let mut tap = Tap::new(self.config, io);
        self.master.on_byte(byte, at_us, &mut tap);
        let heard = tap.heard;
        self.absorb(heard);
    }

    /// When [`poll`](Self::poll) has something to do next (µs): the master's deadline, the
    /// strategy's tick, the end of the match.
    pub fn next_deadline_us(&self) -> Option<u64> {
        let master = self.master.next_deadline_us();
        let match_due = match self.life.phase() {
            Phase::Running => {
                let end = self
                    .life
                    .started_at_us()
                    .map(|s| s + u64::from(self.config.stop_ms) * 1000);
                [Some(self.next_tick_us), end].into_iter().flatten().min()
            }
            // Waiting for inputs: the owner calls again when the panel changes.
            Phase::Booting => Some(0),
            _ => None,
        };
        [master, match_due].into_iter().flatten().min()
    }

    /// One pass at `now_us`: the master's schedule, the lifecycle, and the strategy's tick when
    /// due and the bus is free (between two exchanges). `planner` is the A* scratch memory
    /// (the image keeps it in a static). Returns whether the strategy ticked (the image times
    /// it).
    pub fn poll(&mut self, now_us: u64, planner: &mut Planner50, io: &mut impl IaIo) -> bool {
        let mut tap = Tap::new(self.config, io);
        self.master.poll(now_us, &mut tap);
        let heard = tap.heard;
        self.absorb(heard);
        self.advance(now_us, io);
        if self.life.phase() != Phase::Running
            || now_us < self.next_tick_us
            || self.master.exchange_open()
        {
            return false;
        }
        self.tick(now_us, planner, io);
        true
    }

    fn boards_ready(&self) -> bool {
        let present = |a: Address| self.master.presence(a) == Some(Presence::Present);
        !self.master.discovering()
            && present(self.config.motion_board)
            && self.config.power_board.is_none_or(present)
    }

    fn advance(&mut self, now_us: u64, io: &mut impl IaIo) {
        if self.life.phase() == Phase::Running {
            if self.estop {
                self.end(now_us, EndReason::Estop, io);
            } else if let Some(a) = self.lost {
                self.end(now_us, EndReason::BoardLost(a), io);
            }
        }
        // One change per step; a few in a row at most (boot → waiting → ready).
        for _ in 0..4 {
            let stop_us = u64::from(self.config.stop_ms) * 1000;
            let ready = self.boards_ready();
            match self.life.step(now_us, &self.panel, ready, stop_us) {
                Step::Nothing => return,
                Step::Phase(p) => io.match_event(now_us, MatchEvent::Phase(p)),
                Step::Latched(l) => {
                    io.match_event(now_us, MatchEvent::Phase(self.life.phase()));
                    self.latch(l, now_us, io);
                }
                Step::ResendPose => self.send_pose(now_us, io),
                Step::Start => {
                    if self.play.is_none() {
                        if let Some(l) = self.life.latched() {
                            self.latch(l, now_us, io);
                        }
                    }
                    self.start(now_us, io);
                }
                Step::End(why) => self.ended(now_us, why, io),
            }
        }
    }

    fn latch(&mut self, l: Latched, now_us: u64, io: &mut impl IaIo) {
        io.match_event(now_us, MatchEvent::Latched(l));
        let radius = match l.robot {
            Robot::Big => BIG_RADIUS_MM,
            Robot::Small => SMALL_RADIUS_MM,
        };
        let mut config = Config::new(l.robot, l.colour);
        config.weights = STRATEGY_WEIGHTS[usize::from(l.strategy) % STRATEGY_WEIGHTS.len()];
        // The table is checked when the image is built (`strategy::game2015`); the map's
        // radii are constants in range.
        let (Ok(mut strategy), Ok(map)) = (
            Strategy::new(&game2015::ACTIONS, config),
            table2015::map(Resolution::Mm50, radius),
        ) else {
            return;
        };
        strategy.check_start_points(&map);
        let p = l.colour.apply(game2015::START);
        let start = SetPose {
            x_mm: p.x as i16,
            y_mm: p.y as i16,
            theta_mrad: match l.colour {
                Colour::Yellow => 0,
                Colour::Green => 3142,
            },
        };
        self.pose = p;
        self.play = Some(Play {
            strategy,
            map,
            start,
        });
        self.send_pose(now_us, io);
        // A stop latched before (pressed and released while setting up) is cleared here: the
        // team latches the inputs once the robot is ready to go.
        if let Some(power) = self.config.power_board {
            self.order(
                Frame::new(Address::IA, power, bus_protocol::SetPower { on: true }),
                now_us,
                io,
            );
        }
    }

    fn send_pose(&mut self, now_us: u64, io: &mut impl IaIo) {
        let Some(play) = &self.play else { return };
        let start = play.start;
        self.pose = Point::new(start.x_mm.into(), start.y_mm.into());
        self.order(
            Frame::new(Address::IA, self.config.motion_board, start),
            now_us,
            io,
        );
        io.match_event(
            now_us,
            MatchEvent::PoseSent {
                x_mm: start.x_mm,
                y_mm: start.y_mm,
                theta_mrad: start.theta_mrad,
            },
        );
    }

    fn start(&mut self, now_us: u64, io: &mut impl IaIo) {
        let color = match self.life.latched().map(|l| l.colour) {
            Some(Colour::Green) => TeamColor::Secondary,
            _ => TeamColor::Primary,
        };
        let duration_s = (strategy::MATCH_MS / 1000) as u8;
        self.order(
            Frame::new(
                Address::IA,
                Address::BROADCAST,
                MatchStart { color, duration_s },
            ),
            now_us,
            io,
        );
        self.next_tick_us = now_us;
        io.match_event(
            now_us,
            MatchEvent::Started {
                late_us: self.life.late_us(),
            },
        );
        io.match_event(now_us, MatchEvent::Phase(Phase::Running));
    }

    fn end(&mut self, now_us: u64, why: EndReason, io: &mut impl IaIo) {
        if let Step::End(why) = self.life.end(now_us, why) {
            self.ended(now_us, why, io);
        }
    }

    fn ended(&mut self, now_us: u64, why: EndReason, io: &mut impl IaIo) {
        // Whatever was queued is obsolete; nothing may move from now on.
        self.order(
            Frame::new(Address::IA, Address::BROADCAST, Stop {}),
            now_us,
            io,
        );
        self.order(
            Frame::new(Address::IA, Address::BROADCAST, MatchEnd {}),
            now_us,
            io,
        );
        let score = self.play.as_ref().map_or(0, |p| p.strategy.score());
        io.match_event(now_us, MatchEvent::Ended { why, score });
        io.match_event(now_us, MatchEvent::Phase(Phase::Ended));
    }

    fn tick(&mut self, now_us: u64, planner: &mut Planner50, io: &mut impl IaIo) {
        let tick_us = u64::from(self.config.tick_ms) * 1000;
        // The next tick on the 100 ms grid from the start (a late tick does not shift it).
        while self.next_tick_us <= now_us {
            self.next_tick_us += tick_us;
        }
        self.ticks = self.ticks.wrapping_add(1);
        let Some(play) = &mut self.play else { return };
        let Some(start) = self.life.started_at_us() else {
            return;
        };
        let r = self.config.opponent_radius_mm;
        let mut circles: Vec<Circle, MAX_OPPONENTS> = Vec::new();
        for &p in &self.opponents {
            let _ = circles.push(Circle::new(p, r));
        }
        // At most MAX_OPPONENTS: accepted.
        let _ = play.map.set_opponents(&circles);
        let now_ms = ((now_us - start) / 1000) as u32;
        let out = play.strategy.tick(now_ms, self.pose, &play.map, planner);
        for e in out.events {
            io.match_event(now_us, MatchEvent::Action(e));
        }
        let motion = self.config.motion_board;
        for o in out.orders {
            let frame = match o {
                Order::Goto(p) => {
                    let (Ok(x_mm), Ok(y_mm)) = (i16::try_from(p.x), i16::try_from(p.y)) else {
                        continue;
                    };
                    Frame::new(Address::IA, motion, Goto { x_mm, y_mm })
                }
                Order::Stop => Frame::new(Address::IA, motion, Stop {}),
                Order::Servos(m) => Frame::new(Address::IA, Address::BROADCAST, m),
            };
            self.order(frame, now_us, io);
        }
    }

    fn order(&mut self, frame: Frame, now_us: u64, io: &mut impl IaIo) {
        if let Err(e) = self.master.push_order(&frame) {
            io.match_event(now_us, MatchEvent::OrderLost(e));
        }
    }

    fn absorb(&mut self, heard: Heard) {
        if let Some(p) = heard.pose {
            self.pose = p;
        }
        if let Some(s) = heard.motion {
            self.motion = s;
        }
        if let Some(stopped) = heard.estop {
            self.estop = stopped;
        }
        if let Some(a) = heard.lost {
            self.lost = Some(a);
        }
        if heard.back.is_some() && heard.back == self.lost {
            self.lost = None;
        }
    }
}

/// What the IA keeps of the master's events during one call.
#[derive(Default)]
struct Heard {
    pose: Option<Point>,
    motion: Option<MotionState>,
    estop: Option<bool>,
    lost: Option<Address>,
    back: Option<Address>,
}

/// Passes the master's output to the owner's I/O and keeps what the match needs of it.
struct Tap<'a, I> {
    config: IaConfig,
    io: &'a mut I,
    heard: Heard,
}

impl<'a, I: IaIo> Tap<'a, I> {
    fn new(config: IaConfig, io: &'a mut I) -> Self {
        Tap {
            config,
            io,
            heard: Heard::default(),
        }
    }

    fn required(&self, a: Address) -> bool {
        a == self.config.motion_board || Some(a) == self.config.power_board
    }
}

impl<I: IaIo> MasterIo for Tap<'_, I> {
    fn send(&mut self, bytes: &[u8]) {
        self.io.send(bytes);
    }

    fn event(&mut self, event: MasterEvent) {
        match &event {
            MasterEvent::Received { frame, at_us } => match &frame.message {
                Message::Nack(n) => self.io.match_event(
                    *at_us,
                    MatchEvent::Refused {
                        from: frame.src,
                        instruction: n.instruction,
                        error: n.error,
                    },
                ),
                Message::PoseReport(p) if frame.src == self.config.motion_board => {
                    self.heard.pose = Some(Point::new(p.x_mm.into(), p.y_mm.into()));
                }
                Message::MotionStatus(s) if frame.src == self.config.motion_board => {
                    self.heard.motion = Some(s.state);
                }
                Message::BatteryReport(b) if Some(frame.src) == self.config.power_board => {
                    self.heard.estop =
                        Some(b.estop == bus_protocol::EstopState::Pressed || !b.power_on);
                }
                _ => {}
            },
            MasterEvent::Absent { address, .. } if self.required(*address) => {
                self.heard.lost = Some(*address);
            }
            MasterEvent::Back { address, .. } => self.heard.back = Some(*address),
            _ => {}
        }
        self.io.event(event);
    }
}
