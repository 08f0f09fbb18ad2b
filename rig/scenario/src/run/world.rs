//! The emulated world on the run's virtual clock: the lines (the RS485 bus, each board's
//! AX-12 bus and I/O link, each a bus hub), the emulated boards on them, and the plant. It
//! advances from event to event; the coordinator never lets it past the QEMU boards.
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use bus_hub::{Hub, ManualClock, NodeEvent, WireEvent, WireSink};

use crate::chassis_plant::ChassisPlant;
use crate::match_plant::MatchPlant;
use crate::plant::Plant;
use crate::power_plant::PowerPlant;
use crate::report::ServoSample;

/// Plant sampling period (virtual time).
pub const SAMPLE_NS: u64 = 1_000_000;

/// One line: a hub and everything that crossed it.
pub struct Wire {
    /// `bus`, `ax12:<board>`, `link:<board>`.
    pub name: String,
    /// Its baud rate.
    pub baud: u32,
    /// The medium.
    pub hub: Hub,
    /// Node names, indexed by the hub's node ids.
    pub names: Vec<String>,
    /// Every character, in wire-end order.
    pub events: Vec<WireEvent>,
    /// Nodes that left the line.
    pub node_events: Vec<NodeEvent>,
}

struct Rec<'a> {
    events: &'a mut Vec<WireEvent>,
    node_events: &'a mut Vec<NodeEvent>,
}

impl WireSink for Rec<'_> {
    fn on_wire(&mut self, ev: &WireEvent) {
        self.events.push(*ev);
    }
    fn on_node_event(&mut self, ev: &NodeEvent) {
        self.node_events.push(ev.clone());
    }
}

/// Everything but the QEMU boards.
pub struct World {
    /// The one clock (ns); the hubs hold clones.
    pub clock: ManualClock,
    /// `wires[0]` is the RS485 bus.
    pub wires: Vec<Wire>,
    /// The servo models.
    pub plant: Arc<Mutex<Plant>>,
    /// Servo positions on change.
    pub samples: Vec<ServoSample>,
    last: BTreeMap<u8, u16>,
    next_sample_ns: u64,
    /// Publishes the bus live for `rig tap` (a run works without it).
    pub publisher: Option<Box<dyn WireSink>>,
    /// Lookahead bounds: each says how long from now nothing unknown yet can be delivered
    /// to a QEMU board through one channel (ns; `u64::MAX`: unbounded). See
    /// [`World::lookahead_ns`].
    pub lookahead: Vec<Box<dyn Fn() -> u64>>,
    /// The robot's chassis (motion scenarios), stepped by its board's I/O link.
    pub chassis: Option<Arc<Mutex<ChassisPlant>>>,
    /// The battery and e-stop around the power board (`[power]`), played by its I/O link.
    pub power: Option<Arc<Mutex<PowerPlant>>>,
    /// The IA board's panel, the opponents and its LEDs (`[match]`), played by its I/O link.
    pub match_plant: Option<Arc<Mutex<MatchPlant>>>,
    /// Every node of every line says when it has something to do (the lockstep: no serial
    /// port, whose bytes arrive unannounced): a line with nothing due is not stepped.
    pub lines_announce: bool,
}

impl World {
    /// A world at time 0 with `plant` and no lines yet.
    pub fn new(clock: ManualClock, plant: Arc<Mutex<Plant>>) -> World {
        World {
            clock,
            wires: Vec::new(),
            plant,
            samples: Vec::new(),
            last: BTreeMap::new(),
            next_sample_ns: 0,
            publisher: None,
            lookahead: Vec::new(),
            chassis: None,
            power: None,
            match_plant: None,
            lines_announce: false,
        }
    }

    /// The time the world has reached.
    pub fn now_ns(&self) -> u64 {
        use bus_hub::Clock;
        self.clock.now_ns()
    }

    /// How far past now the QEMU boards may run before a byte that is not known yet could
    /// be due to one of them: the smallest bound of every channel (the bus while an exchange
    /// is open, each AX-12 bus's reply delay, each I/O link before its straps).
    pub fn lookahead_ns(&self) -> u64 {
        self.lookahead.iter().map(|f| f()).min().unwrap_or(u64::MAX)
    }

    /// The shortest character time of any line: the lockstep's exact quantum.
    pub fn char_ns_min(&self) -> u64 {
        self.wires
            .iter()
            .map(|w| w.hub.chars_time_ns(1))
            .min()
            .unwrap_or(10_000)
    }

    /// The next time something in the world is due.
    pub fn next_deadline(&self) -> u64 {
        self.wires
            .iter()
            .filter_map(|w| w.hub.next_deadline_ns())
            .fold(self.next_sample_ns, u64::min)
    }

    /// Steps every line and the plant through each event up to `t_ns`, in time order: at each
    /// event, the lines due then (a line with nothing due is not stepped: its nodes are polled
    /// for their deadlines only, once per event).
    pub fn advance_to(&mut self, t_ns: u64) {
        let mut deadlines: Vec<Option<u64>> = Vec::with_capacity(self.wires.len());
        loop {
            let now = self.now_ns();
            deadlines.clear();
            deadlines.extend(self.wires.iter().map(|w| w.hub.next_deadline_ns()));
            let due = deadlines
                .iter()
                .flatten()
                .copied()
                .fold(self.next_sample_ns, u64::min)
                .max(now);
            if due > t_ns {
                break;
            }
            self.clock.set_ns(due);
            let busy = self.step_due(due, &deadlines);
            // Something that asked to run now and did nothing must not stall time.
            if !busy && self.next_deadline() <= due {
                if due + 1 > t_ns {
                    break;
                }
                self.clock.set_ns(due + 1);
            }
        }
        self.clock.set_ns(t_ns);
    }

    /// Steps the lines whose deadline (`deadlines`, by line) is due at the clock's time `now`,
    /// and samples the plant when due; whether anything happened.
    fn step_due(&mut self, now: u64, deadlines: &[Option<u64>]) -> bool {
        let mut busy = false;
        for (i, w) in self.wires.iter_mut().enumerate() {
            let due = deadlines
                .get(i)
                .copied()
                .flatten()
                .is_some_and(|d| d <= now);
            if self.lines_announce && !due {
                continue;
            }
            let mut rec = Rec {
                events: &mut w.events,
                node_events: &mut w.node_events,
            };
            let report = match (i, self.publisher.as_mut()) {
                (0, Some(p)) => {
                    let mut both = (&mut rec, p);
                    w.hub.step(&mut both as &mut dyn WireSink)
                }
                _ => w.hub.step(&mut rec),
            };
            busy |= report.scheduled > 0 || report.delivered > 0;
        }
        if now >= self.next_sample_ns {
            self.sample(now);
            self.next_sample_ns = now - now % SAMPLE_NS + SAMPLE_NS;
            busy = true;
        }
        busy
    }

    fn sample(&mut self, now_ns: u64) {
        let now_us = now_ns / 1000;
        let positions = self
            .plant
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .positions(now_us);
        for (id, position) in positions {
            if self.last.insert(id, position) != Some(position) {
                self.samples.push(ServoSample {
                    t_us: now_us,
                    id,
                    position,
                });
            }
        }
    }
}
