//! The judges: each kind of expectation of a spec, checked against what the runner measured
//! ([`Measured`]), is a unit of its own with its own tests: [`arrival`] (servos reach their
//! destinations in the order's time), [`still`] (the servos no order moves stay put), [`bus`]
//! (no decode errors, collisions or timeouts), [`polled`] (a board keeps answering),
//! [`power`] (the e-stop cuts the MOSFET in time, the reported voltage is the pack's),
//! [`latency`] (the answer latency budget, on the wire). The motion expectations are judged
//! against the chassis's ground truth (`run/motion/`). `report::check` calls them in the spec's
//! order.
use std::collections::BTreeMap;

use serde::Serialize;

use crate::chassis_plant::TruthSample;
use crate::power_plant::PowerRecord;
use crate::trace::TraceFrame;
use run_format::report::{BusHealth, ClockFigures, Fate, Line};

pub mod arrival;
pub mod bus;
pub mod latency;
pub mod polled;
pub mod power;
pub mod still;

/// One sampled servo position of the plant.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ServoSample {
    /// Run time, µs.
    pub t_us: u64,
    /// Global servo ID.
    pub id: u8,
    /// Position in the servo's destination units.
    pub position: u16,
}

/// What the runner measured, for the judges.
pub struct Measured<'a> {
    /// Sampled servo positions, in time order.
    pub samples: &'a [ServoSample],
    /// Initial position of every servo of the plant.
    pub initial: &'a [(u8, u16)],
    /// When each stimulus went on the wire, ns.
    pub stimuli_sent_ns: &'a [u64],
    /// Decoded frames.
    pub frames: &'a [TraceFrame],
    /// Bus health.
    pub bus: BusHealth,
    /// Latency samples per node measured on the wire (the run's clock), ns.
    pub latency: BTreeMap<String, Vec<u64>>,
    /// Latency samples per node the boards measured themselves (guest clock), ns.
    pub firmware_latency: BTreeMap<String, Vec<u64>>,
    /// The clock's figures.
    pub clock: ClockFigures,
    /// The lines.
    pub lines: Vec<Line>,
    /// Boards that left early.
    pub faults: BTreeMap<String, Fate>,
    /// What the power plant saw (`[power]` scenarios).
    pub power: Option<PowerRecord>,
    /// The chassis's ground truth (motion scenarios).
    pub truth: &'a [TruthSample],
}

#[cfg(test)]
impl Measured<'_> {
    /// Nothing measured (the judges' tests fill in what they judge).
    pub(crate) fn nothing() -> Measured<'static> {
        Measured {
            samples: &[],
            initial: &[],
            stimuli_sent_ns: &[],
            frames: &[],
            bus: BusHealth::default(),
            latency: BTreeMap::new(),
            firmware_latency: BTreeMap::new(),
            clock: ClockFigures::default(),
            lines: Vec::new(),
            faults: BTreeMap::new(),
            power: None,
            truth: &[],
        }
    }
}
