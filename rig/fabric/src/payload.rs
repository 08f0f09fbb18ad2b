//! The `#[repr(C)]` payloads carried over shared memory.

use iceoryx2::prelude::ZeroCopySend;

/// Most nodes a [`RunInfo`] can name.
pub const MAX_RUN_NODES: usize = 16;
/// Longest node name a [`RunInfo`] keeps (longer names are truncated there).
pub const RUN_NODE_NAME_LEN: usize = 24;
/// PWM channels per actuator command (a multi-function board has 6 PWM servos).
pub const PWM_CHANNELS: usize = 6;
/// Servos per plant-state sample.
pub const MAX_PLANT_SERVOS: usize = 32;

/// A payload type of a fabric service. Implemented for the payloads of this module.
pub trait Payload: Copy + core::fmt::Debug + ZeroCopySend + 'static {
    /// Subscriber buffer depth (samples kept for a slow subscriber; the oldest are dropped).
    const BUFFER: usize;
    /// Samples a newly connected subscriber receives from the past.
    const HISTORY: usize;
}

/// [`WireSample::kind`]: one character on the bus.
pub const WIRE_KIND_CHAR: u8 = 0;
/// [`WireSample::kind`]: the node left the bus (`start_ns` = when the hub noticed).
pub const WIRE_KIND_NODE_GONE: u8 = 1;

/// One bus wire character (service `rig/<run>/bus/wire`); see `bus_hub::WireEvent`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("rig::WireSample")]
pub struct WireSample {
    /// Wire start, ns of run time.
    pub start_ns: u64,
    /// Wire end, ns of run time.
    pub end_ns: u64,
    /// Publisher's monotonic clock (CLOCK_MONOTONIC ns) at send, for hop-latency measurement.
    pub sent_mono_ns: u64,
    /// Driving node id (index into the run's node names).
    pub node: u16,
    /// Byte driven.
    pub byte: u8,
    /// Byte on the line (differs from `byte` if collided).
    pub line: u8,
    /// `bus_hub::WireFlags` bits.
    pub flags: u8,
    /// [`WIRE_KIND_CHAR`] or [`WIRE_KIND_NODE_GONE`].
    pub kind: u8,
    /// Padding (zero).
    pub _pad: [u8; 2],
}

impl WireSample {
    /// Converts a hub wire event.
    pub fn from_event(ev: &bus_hub::WireEvent) -> Self {
        Self {
            start_ns: ev.start_ns,
            end_ns: ev.end_ns,
            sent_mono_ns: 0,
            node: ev.node.0,
            byte: ev.byte,
            line: ev.line,
            flags: ev.flags.0,
            kind: WIRE_KIND_CHAR,
            _pad: [0; 2],
        }
    }

    /// Back to a hub wire event (for [`WIRE_KIND_CHAR`] samples).
    pub fn to_event(&self) -> bus_hub::WireEvent {
        bus_hub::WireEvent {
            node: bus_hub::NodeId(self.node),
            byte: self.byte,
            line: self.line,
            start_ns: self.start_ns,
            end_ns: self.end_ns,
            flags: bus_hub::WireFlags(self.flags),
        }
    }
}

impl Payload for WireSample {
    const BUFFER: usize = 4096;
    const HISTORY: usize = 0;
}

/// Actuator outputs of one board (service `rig/<run>/io/<node>/actuators`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("rig::ActuatorCommand")]
pub struct ActuatorCommand {
    /// Increments with every command from one publisher.
    pub seq: u64,
    /// Run time of the command, ns.
    pub t_ns: u64,
    /// PWM pulse widths in µs, per channel (0 = output off).
    pub pwm_us: [u16; PWM_CHANNELS],
    /// Bit i set: channel i is driven.
    pub enabled_mask: u8,
    /// Padding (zero).
    pub _pad: [u8; 3],
}

impl Payload for ActuatorCommand {
    const BUFFER: usize = 64;
    const HISTORY: usize = 1;
}

/// State of one servo in the plant.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("rig::ServoState")]
pub struct ServoState {
    /// Position in the servo's own unit (AX-12: 0..=1023; PWM servo: pulse width µs).
    pub position: u16,
    /// Goal position, same unit.
    pub goal: u16,
    /// Global servo id (board address x 10 + local id).
    pub id: u8,
    /// 1 while moving.
    pub moving: u8,
    /// Padding (zero).
    pub _pad: [u8; 2],
}

/// Plant state of the servos (service `rig/<run>/plant/servos`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rig::PlantServos")]
pub struct PlantServos {
    /// Run time of the state, ns.
    pub t_ns: u64,
    /// Valid entries in `servos`.
    pub count: u32,
    /// Padding (zero).
    pub _pad: u32,
    /// Servo states, `count` valid.
    pub servos: [ServoState; MAX_PLANT_SERVOS],
}

impl Default for PlantServos {
    fn default() -> Self {
        Self {
            t_ns: 0,
            count: 0,
            _pad: 0,
            servos: [ServoState::default(); MAX_PLANT_SERVOS],
        }
    }
}

impl PlantServos {
    /// The valid servo entries.
    pub fn valid(&self) -> &[ServoState] {
        &self.servos[..(self.count as usize).min(MAX_PLANT_SERVOS)]
    }
}

impl Payload for PlantServos {
    const BUFFER: usize = 64;
    const HISTORY: usize = 1;
}

/// Description of a run (service `rig/<run>/run`, history 1). The same facts are also service
/// attributes, readable without a publisher round trip (see `crate::list_runs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rig::RunInfo")]
pub struct RunInfo {
    /// Wall-clock start of the run, ns since the Unix epoch.
    pub start_unix_ns: u64,
    /// Bus baud rate.
    pub baud: u32,
    /// Process id of the run.
    pub pid: u32,
    /// Valid entries in `node_names`.
    pub node_count: u16,
    /// Padding (zero).
    pub _pad: [u8; 6],
    /// Node names by node id, NUL-padded UTF-8 (truncated to [`RUN_NODE_NAME_LEN`] bytes).
    pub node_names: [[u8; RUN_NODE_NAME_LEN]; MAX_RUN_NODES],
}

impl RunInfo {
    /// The name of node `id`, if any.
    pub fn node_name(&self, id: u16) -> Option<&str> {
        if id >= self.node_count || usize::from(id) >= MAX_RUN_NODES {
            return None;
        }
        let raw = &self.node_names[usize::from(id)];
        let len = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
        core::str::from_utf8(&raw[..len]).ok()
    }
}

impl Payload for RunInfo {
    const BUFFER: usize = 4;
    const HISTORY: usize = 1;
}
