//! # lockstep: one virtual clock for the rig and its QEMU boards
//!
//! Each QEMU board runs `-icount shift=3` (guest time = instructions × 8 ns) with the rig's TCG
//! plugin (`rig/qemu-lockstep`), which stops the vCPU at a *horizon* the rig grants and waits
//! there (the barrier). The rig advances its whole world (bus hub, emulated boards, plant,
//! trace) to the horizon, delivers what is due, and grants the next one. Nothing depends on
//! host time: a loaded host only makes a run slower.
//!
//! This crate is what the two sides share, and the only code they share:
//! - [`layout`]: the shared-memory region of one node ([`NodeShm`]): the grant (horizon, UARTs
//!   to synchronise), the parked state, and a ring of transmitted bytes, each stamped by the
//!   plugin with the instruction that wrote the UART's data register;
//! - [`Region`]: the region itself, a `memfd` the rig creates and QEMU opens through
//!   `/proc/<pid>/fd/<fd>` (nothing is left in `/dev/shm`, whatever happens to either side);
//! - [`RigPort`] and [`PluginPort`]: the two ends of the barrier.
//!
//! ## Why not iceoryx2 here
//! The barrier is crossed once per quantum (10 µs of guest time, one character at 1 Mbaud):
//! a grant and a park. iceoryx2's publish-subscribe hop costs 1.4 µs at the median on this kind
//! of machine (`cargo bench -p fabric --bench hop_latency`), so a round trip would cost ~2.8 µs,
//! more than a quarter of each quantum, plus an allocation-free but non-trivial sample loan per
//! message. Two atomics in a shared mapping cost one cache-line transfer each way; see
//! `cargo bench -p lockstep` for the figure. iceoryx2 keeps carrying what is not on the critical
//! path (the live bus for `rig tap`).
//!
//! ## Receive path
//! Bytes *to* a guest UART go through its chardev socket while the vCPU is parked; the rig then
//! waits until QEMU has read them (`SIOCOUTQ` of its end is 0) and asks the plugin to read the
//! UART's flag register before resuming. That read takes QEMU's big lock, so it completes only
//! after the chardev handler has put the byte into the UART and raised its interrupt: the guest
//! sees the byte at the parked instruction, every time.
#![warn(missing_docs)]

pub mod layout;
mod plugin_side;
mod region;
mod rig_side;
pub mod spin;

pub use layout::{NodeShm, TxEntry, NS_PER_INSN};
pub use plugin_side::{Grant, PluginPort, Staged};
pub use region::{Region, RegionError};
pub use rig_side::{Counters, RigPort};

#[cfg(test)]
mod tests;
