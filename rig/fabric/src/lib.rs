//! # fabric: the rig's iceoryx2 shared-memory services
//!
//! The rig's components (bus hub, plant, emulated boards, recorder, `rig tap`) exchange over
//! iceoryx2 (0.10) publish-subscribe services so they can live in separate processes. This crate
//! wraps iceoryx2 completely: users see [`Fabric`], typed [`Publisher`]s / [`Subscriber`]s of
//! the `#[repr(C)]` payloads below, and never touch iceoryx2 types.
//!
//! ## Services (all under a per-run prefix, so two runs never mix)
//! | service | payload | buffer / history |
//! |---|---|---|
//! | `rig/<run>/bus/wire` | [`WireSample`] (node id, byte, line byte, start/end ns, flags) | 4096 / 0 |
//! | `rig/<run>/io/<node>/actuators` | [`ActuatorCommand`] (6 PWM widths µs, seq) | 64 / 1 |
//! | `rig/<run>/plant/servos` | [`PlantServos`] (per servo id: position, goal, moving; time) | 64 / 1 |
//! | `rig/<run>/run` | [`RunInfo`] + service attributes (node names by id, baud, start, pid) | 4 / 1 |
//!
//! A run is announced with [`Fabric::announce_run`]; [`list_runs`] finds live runs in any
//! process and [`Fabric::describe_run`] reads one run's description (from the service's
//! attributes: no publisher round trip, so it works even while the run publishes nothing).
//!
//! ## Late subscribers
//! iceoryx2 delivers a sample only to subscribers connected when it is sent. Services with
//! history 1 (actuators, plant, run) hand the last sample to a new subscriber at the
//! publisher's next send or [`Publisher::refresh`]. For the wire, open subscribers before the
//! run starts and use [`Publisher::wait_for_subscribers`] as the handshake (a live `rig tap`
//! simply starts from what it sees).
//!
//! ## Waiting: polling with backoff, not event waits
//! A subscriber waits with [`Subscriber::recv_timeout`]: it busy-polls for
//! [`WaitPolicy::spin`], then polls with `sched_yield` until [`WaitPolicy::yield_until`], then
//! sleeps with exponential backoff up to [`WaitPolicy::max_sleep`]. We chose this over an
//! iceoryx2 event service + WaitSet because:
//! - an event wait costs ~8-12 µs per hop on this machine versus ~2 µs for a polled hop, and
//!   every publish would need a `notify` syscall — on the bus hub's thread, whose timing is the
//!   one that matters;
//! - consumers here are either tight loops that poll anyway (plant, emulated boards: use
//!   [`WaitPolicy::LOW_LATENCY`]) or observers for which ms latency is fine ([`WaitPolicy::RELAXED`]).
//!
//! The trade-off: a spinning subscriber burns its core while it spins, and on the 2-core
//! machine a spinning thread gets preempted (p99.9 in the ms range); the bounded spin window and
//! the backoff keep an idle subscriber at near-zero CPU. See `benches/hop_latency.rs`.
//!
//! ## Cleanup
//! Every [`Fabric`] owns one iceoryx2 node; ports and nodes release their shared memory when
//! dropped (also during unwinding after a panic). Creating a `Fabric` (and [`list_runs`]) first
//! removes the resources of dead processes (`try_cleanup_dead_nodes`). iceoryx2 catches
//! SIGINT/SIGTERM so that loops can end cleanly: check [`Fabric::termination_requested`].

#![warn(missing_docs)]

mod error;
mod names;
mod payload;
mod ports;
mod run;
mod sink;

pub use error::FabricError;
pub use names::{RunName, Topic, PREFIX};
pub use payload::{
    ActuatorCommand, Payload, PlantServos, RunInfo, ServoState, WireSample, MAX_PLANT_SERVOS,
    MAX_RUN_NODES, PWM_CHANNELS, RUN_NODE_NAME_LEN, WIRE_KIND_CHAR, WIRE_KIND_NODE_GONE,
};
pub use ports::{Fabric, Publisher, Subscriber, WaitPolicy};
pub use run::{list_runs, RunAnnouncement, RunDescription};
pub use sink::WirePublisherSink;

/// `CLOCK_MONOTONIC` now, in ns: a clock shared by every process of the machine (used for
/// [`WireSample::sent_mono_ns`] and cross-process latency measurements).
pub fn mono_now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
