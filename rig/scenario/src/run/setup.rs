//! Phase 2: the world around the boards, on one clock: the virtual one around QEMU boards in
//! lockstep, or host time around boards the caller connected (see [`super::host`]).
use std::sync::{Arc, Mutex};

use bus_hub::{BusNode, Hub, HubConfig, ManualClock, ResponderNode};
use bus_protocol::instructions::MoveServos;
use bus_protocol::{Address, Frame};
use rig_qemu::Straps;

use super::board::Seat;
use super::error::RunError;
use super::host::HostBoards;
use super::link::LinkPeer;
use super::options::RunOptions;
use super::qemu_line::QemuLine;
use super::world::{Wire, World};
use crate::chassis_plant::ChassisPlant;
use crate::ia::{EmulatedIa, IaRecord};
use crate::match_plant::MatchPlant;
use crate::plant::Plant;
use crate::power_plant::PowerPlant;
use crate::spec::{NodeSpec, Scenario};

/// Baud rate of the AX-12 buses and the I/O links.
pub(super) const AUX_BAUD: u32 = 1_000_000;

/// The world and what the runner keeps of its set-up.
pub(super) struct Setup {
    pub world: World,
    pub record: Arc<Mutex<IaRecord>>,
    pub has_ia: bool,
    /// The shortest character time of any line: the exact quantum.
    pub char_ns_min: u64,
    /// Kept alive while the run goes on: `rig tap` finds the run by it.
    pub _announcement: Option<fabric::RunAnnouncement>,
    pub _fabric: Option<fabric::Fabric>,
}

/// (time zero, finished) of the emulated IA.
pub(super) fn ia_state(record: &Mutex<IaRecord>) -> (Option<u64>, bool) {
    let r = record.lock().unwrap_or_else(|e| e.into_inner());
    (r.t0_ns, r.finished)
}

pub(super) fn wire(
    name: String,
    baud: u32,
    clock: &ManualClock,
    nodes: Vec<Box<dyn BusNode>>,
) -> Result<Wire, RunError> {
    wire_with(name, HubConfig::new(baud), clock, nodes)
}

/// A line with `cfg` (a board's I/O link is full duplex: [`HubConfig::full_duplex`]).
pub(super) fn wire_with(
    name: String,
    cfg: HubConfig,
    clock: &ManualClock,
    nodes: Vec<Box<dyn BusNode>>,
) -> Result<Wire, RunError> {
    let baud = cfg.baud;
    let mut hub =
        Hub::with_clock(cfg, Box::new(clock.clone())).map_err(|e| RunError::Hub(e.to_string()))?;
    let names = nodes.iter().map(|n| n.name().to_string()).collect();
    for node in nodes {
        hub.add_node(node);
    }
    Ok(Wire {
        name,
        baud,
        hub,
        names,
        events: Vec::new(),
        node_events: Vec::new(),
    })
}

/// The boards the world is built around.
pub(super) enum Boards<'a> {
    /// QEMU boards in lockstep: the world plays their bus, AX-12 and link UARTs.
    Lockstep(&'a [Seat]),
    /// Boards on host time: their bus nodes, and the AX-12 buses the rig serves.
    Host(&'a mut HostBoards),
}

pub(super) fn setup(
    scenario: &Scenario,
    opts: &RunOptions,
    boards: Boards<'_>,
) -> Result<Setup, RunError> {
    let clock = ManualClock::new();
    let plant = Arc::new(Mutex::new(Plant::new(&scenario.servos)));
    let mut world = World::new(clock.clone(), plant.clone());
    world.chassis = scenario
        .chassis
        .as_ref()
        .map(|c| Arc::new(Mutex::new(ChassisPlant::new(c))));
    world.power = scenario.power.as_ref().map(|p| {
        let mut plant = PowerPlant::new(p.clone(), world.chassis.clone());
        if !scenario
            .nodes
            .iter()
            .any(|n| matches!(n, NodeSpec::EmulatedIa { .. }))
        {
            // No discovery: the scenario's time zero is the boot.
            plant.set_t0(0);
        }
        Arc::new(Mutex::new(plant))
    });
    world.match_plant = scenario
        .r#match
        .as_ref()
        .map(|m| Arc::new(Mutex::new(MatchPlant::new(m.clone()))));
    let schedule = stimuli(scenario)?;
    let record = Arc::new(Mutex::new(IaRecord::default()));
    let mut has_ia = false;
    let char_ns = |baud: u32| bus_protocol::LineConfig::with_baud(baud).char_time_ns();
    let bus_char_ns = char_ns(scenario.bus.baud);

    // The bus: every node in spec order.
    let mut nodes: Vec<Box<dyn BusNode>> = Vec::new();
    for node in &scenario.nodes {
        match node {
            NodeSpec::EmulatedIa {
                name,
                poll,
                poll_period_ms,
                answer_timeout_ms,
                poll_budget,
                discovery_ms,
            } => {
                has_ia = true;
                let config = EmulatedIa::config(
                    bus_protocol::LineConfig::with_baud(scenario.bus.baud),
                    poll_period_ms * 1_000_000,
                    answer_timeout_ms * 1_000_000,
                    discovery_ms * 1_000_000,
                    *poll_budget,
                );
                if let Some(script) = &opts.replay {
                    // A replay: the recorded frames at their times; the world knows them all.
                    let node = crate::replay::ReplayIa::new(script, record.clone());
                    nodes.push(Box::new(ResponderNode::new(name.clone(), node)));
                    world.lookahead.push(Box::new(move || bus_char_ns));
                    continue;
                }
                let ia = EmulatedIa::new(
                    config,
                    poll,
                    scenario.duration_ms * 1_000_000,
                    schedule.clone(),
                    record.clone(),
                );
                // Only the IA speaks unasked: while no question is out, no board drives the
                // bus before the IA's next transmission, which the world knows.
                let open = ia.exchange_open();
                world.lookahead.push(Box::new(move || {
                    if open.load(std::sync::atomic::Ordering::Relaxed) {
                        bus_char_ns
                    } else {
                        u64::MAX
                    }
                }));
                nodes.push(Box::new(ResponderNode::new(name.clone(), ia)));
            }
            NodeSpec::Qemu { name, .. } | NodeSpec::Native { name, .. } => {
                if let Boards::Lockstep(boards) = &boards {
                    let b = boards
                        .iter()
                        .map(|s| &s.board)
                        .find(|b| b.name() == name)
                        .expect("booted");
                    nodes.push(Box::new(QemuLine::new(name.clone(), b.lines()[0].clone())));
                }
            }
        }
    }
    let boards = match boards {
        Boards::Lockstep(boards) => boards,
        Boards::Host(host) => {
            // One node per port: boards sharing an adapter share a node.
            nodes.append(&mut host.bus);
            let bus = wire("bus".into(), scenario.bus.baud, &clock, nodes)?;
            let (announcement, fabric) = publish(&mut world, scenario, bus);
            for (board, node) in std::mem::take(&mut host.ax12) {
                let address = node_address(scenario, &board);
                let servos = plant
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .ax12_bus(address);
                world.wires.push(wire(
                    format!("ax12:{board}"),
                    AUX_BAUD,
                    &clock,
                    vec![node, Box::new(ResponderNode::new("ax12", servos))],
                )?);
            }
            let char_ns_min = world.char_ns_min();
            super::boot::say(
                opts,
                format!(
                    "running {} for {} ms on the host clock",
                    scenario.name, scenario.duration_ms
                ),
            );
            return Ok(Setup {
                world,
                record,
                has_ia,
                char_ns_min,
                _announcement: announcement,
                _fabric: fabric,
            });
        }
    };
    // On the virtual clock every node announces its work (no serial port).
    world.lines_announce = true;
    if !has_ia {
        // Without the emulated IA (the master is a QEMU board, or there is none) nothing
        // says when the boards may speak: every step is the plain quantum.
        world.lookahead.push(Box::new(move || bus_char_ns));
    }
    let bus = wire("bus".into(), scenario.bus.baud, &clock, nodes)?;
    let (announcement, fabric) = publish(&mut world, scenario, bus);

    // Each board's AX-12 bus (its aux UART) and I/O link.
    for b in boards.iter().map(|s| &s.board) {
        let (straps, address) = scenario
            .nodes
            .iter()
            .find_map(|n| match n.board() {
                Some((name, address, jumpers)) if name == b.name() => Some((
                    Straps {
                        address_switches: address,
                        jumpers,
                    },
                    address,
                )),
                _ => None,
            })
            .expect("a booted board is in the spec");
        let servos = plant
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .ax12_bus(address);
        world
            .lookahead
            .push(Box::new(servos.lookahead(char_ns(AUX_BAUD))));
        let chassis = world.chassis.clone().filter(|_| {
            scenario
                .chassis
                .as_ref()
                .is_some_and(|c| c.board == address)
        });
        let mut peer = LinkPeer::new(address, straps, plant.clone(), chassis).with_wfi(b.sleeps());
        if let Some(p) = world
            .power
            .clone()
            .filter(|_| scenario.power.as_ref().is_some_and(|p| p.board == address))
        {
            peer = peer.with_power(p);
        }
        if let Some(m) = world
            .match_plant
            .clone()
            .filter(|_| address == bus_protocol::Address::IA.raw())
        {
            peer = peer.with_match(m);
        }
        // The rig's end of the link speaks once, answering the board's Hello.
        let hello = peer.hello.clone();
        let link_char_ns = char_ns(AUX_BAUD);
        world.lookahead.push(Box::new(move || {
            if hello.load(std::sync::atomic::Ordering::Relaxed) {
                u64::MAX
            } else {
                link_char_ns
            }
        }));
        world.wires.push(wire(
            format!("ax12:{}", b.name()),
            AUX_BAUD,
            &clock,
            vec![
                Box::new(QemuLine::new(b.name(), b.lines()[1].clone())),
                Box::new(ResponderNode::new("ax12", servos)),
            ],
        )?);
        // A UART with its own TX and RX wires: the rig's pushes and the board's frames cross.
        world.wires.push(wire_with(
            format!("link:{}", b.name()),
            HubConfig::full_duplex(AUX_BAUD),
            &clock,
            vec![
                Box::new(QemuLine::new(b.name(), b.lines()[2].clone())),
                Box::new(ResponderNode::new("rig", peer)),
            ],
        )?);
    }
    let char_ns_min = world.char_ns_min();
    super::boot::say(
        opts,
        format!(
            "running {} for {} ms on the virtual clock",
            scenario.name, scenario.duration_ms
        ),
    );
    Ok(Setup {
        world,
        record,
        has_ia,
        char_ns_min,
        _announcement: announcement,
        _fabric: fabric,
    })
}

/// Adds the bus to the world and publishes it live for `rig tap` (a run works without it).
fn publish(
    world: &mut World,
    scenario: &Scenario,
    bus: Wire,
) -> (Option<fabric::RunAnnouncement>, Option<fabric::Fabric>) {
    let fabric = fabric::RunName::new(&scenario.name)
        .ok()
        .and_then(|run| fabric::Fabric::open(&run, "hub").ok());
    let announcement = fabric
        .as_ref()
        .and_then(|f| f.announce_run(&bus.names, bus.baud).ok());
    world.publisher = fabric
        .as_ref()
        .and_then(|f| fabric::WirePublisherSink::new(f).ok())
        .map(|p| Box::new(p) as Box<dyn bus_hub::WireSink>);
    world.wires.push(bus);
    (announcement, fabric)
}

/// The address of the spec's board `name` (0 if there is none: the caller checked).
fn node_address(scenario: &Scenario, name: &str) -> u8 {
    scenario
        .nodes
        .iter()
        .find_map(|n| match n {
            NodeSpec::Qemu {
                name: n, address, ..
            } if n == name => Some(*address),
            _ => None,
        })
        .unwrap_or(0)
}

/// The scenario's stimuli as bytes from the IA, at their times (ns after discovery). With a
/// chassis, a `SetPose` to its board at time 0 comes first (the odometry starts where the
/// chassis is): the IA's record then holds one more stimulus than the spec.
fn stimuli(scenario: &Scenario) -> Result<Vec<(u64, Vec<u8>)>, RunError> {
    let mut out = Vec::new();
    let unicast = |index: usize, board: u8, msg: bus_protocol::Message| {
        let dst = Address::multi_function(board).map_err(|e| RunError::Stimulus {
            index,
            message: e.to_string(),
        })?;
        Frame::new(Address::IA, dst, msg)
            .to_bytes()
            .map(|b| b.to_vec())
            .map_err(|e| RunError::Stimulus {
                index,
                message: e.to_string(),
            })
    };
    if let Some(c) = &scenario.chassis {
        out.push((0, unicast(0, c.board, c.set_pose().into())?));
    }
    for (index, stim) in scenario.stimuli.iter().enumerate() {
        if let Some(p) = stim.set_power {
            let msg = bus_protocol::SetPower { on: p.on };
            let bytes = Frame::new(Address::IA, Address::POWER, msg)
                .to_bytes()
                .map_err(|e| RunError::Stimulus {
                    index,
                    message: e.to_string(),
                })?;
            out.push((stim.at_ms * 1_000_000, bytes.to_vec()));
            continue;
        }
        if let Some(order) = stim.motion() {
            out.push((
                stim.at_ms * 1_000_000,
                unicast(index, order.board(), order.message())?,
            ));
            continue;
        }
        if let Some(raw) = stim.raw_bytes() {
            let bytes = raw.map_err(|message| RunError::Stimulus { index, message })?;
            out.push((stim.at_ms * 1_000_000, bytes));
            continue;
        }
        let Some(mv) = &stim.move_servos else {
            continue;
        };
        let entries: Vec<(u8, u16, u16)> =
            mv.servos.iter().map(|e| (e[0] as u8, e[1], e[2])).collect();
        let msg = MoveServos::new(mv.time_ms, &entries).map_err(|e| RunError::Stimulus {
            index,
            message: e.to_string(),
        })?;
        let frame = Frame::new(Address::IA, Address::BROADCAST, msg);
        let bytes = frame.to_bytes().map_err(|e| RunError::Stimulus {
            index,
            message: e.to_string(),
        })?;
        out.push((stim.at_ms * 1_000_000, bytes.to_vec()));
    }
    Ok(out)
}
