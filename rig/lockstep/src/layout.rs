//! The shared-memory layout: one [`NodeShm`] per QEMU board, mapped by the rig and by the
//! board's lockstep plugin. Every field the other side reads is an atomic; the two sides write
//! disjoint cache lines.
use std::sync::atomic::{AtomicU32, AtomicU64};

/// Identifies a mapped region as ours ("RIGLOCK1").
pub const MAGIC: u64 = u64::from_le_bytes(*b"RIGLOCK1");
/// Layout version; the plugin refuses a region of another version.
pub const LAYOUT_VERSION: u32 = 4;
/// Entries of the transmit ring. One quantum (10 µs = 1250 instructions) cannot store more
/// than 1250 bytes, and the rig empties the ring at every barrier.
pub const TX_RING: usize = 4096;
/// Nanoseconds of guest time per instruction (`-icount shift=3`).
pub const NS_PER_INSN: u64 = 8;

/// The plugin's state, [`NodeShm::state`].
pub mod state {
    /// The plugin has not attached yet.
    pub const NOT_STARTED: u32 = 0;
    /// The vCPU runs towards its horizon.
    pub const RUNNING: u32 = 1;
    /// The vCPU waits at the barrier.
    pub const PARKED: u32 = 2;
    /// QEMU is exiting (the plugin's atexit callback ran).
    pub const EXITED: u32 = 3;
}

/// One byte a guest UART transmitted, stamped with the instruction that wrote it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TxEntry {
    /// Guest time of the write: instructions executed × [`NS_PER_INSN`].
    pub t_ns: u64,
    /// Which UART (0 = bus, 1 = aux, 2 = I/O link).
    pub uart: u32,
    /// The byte.
    pub byte: u32,
}

/// The rig's half (written by the rig, read by the plugin).
#[repr(C, align(64))]
#[derive(Debug)]
pub struct RigSide {
    /// [`MAGIC`] once the rig has initialised the region.
    pub magic: AtomicU64,
    /// [`LAYOUT_VERSION`].
    pub version: AtomicU32,
    /// Bit `u` set: before resuming, the plugin reads UART `u`'s flag register, which waits
    /// until QEMU's main loop has put the bytes just written to that UART's socket into the
    /// UART (see the crate docs).
    pub sync_mask: AtomicU32,
    /// The vCPU may run until its guest time reaches this (ns).
    pub horizon_ns: AtomicU64,
    /// Incremented by every grant (published with `Release` after `horizon_ns`/`sync_mask`).
    pub grant_seq: AtomicU64,
    /// Read position of the transmit ring.
    pub tx_tail: AtomicU64,
    /// Set to make the plugin stop waiting (the rig is shutting the node down).
    pub release: AtomicU32,
    /// Futex word the plugin sleeps on: bumped after every grant and release.
    pub grant_word: AtomicU32,
    /// The rig sleeps on `PluginSide::park_word` (the plugin must wake it).
    pub rig_sleeping: AtomicU32,
    /// How long a waiter yields before it sleeps on the futex, ns; 0: never sleep (the rig
    /// sets it when lockstep threads outnumber the CPUs, see [`crate::spin`]).
    pub sleep_after_ns: AtomicU64,
    /// UARTs whose flag register the plugin reads at every park ([`PluginSide::fr`]).
    pub watch_mask: AtomicU32,
    /// Bytes for each UART of a board parked asleep, handed to the UART by the plugin with
    /// the grant (`rx_len[u]` of them, little-endian in `rx[u]`): QEMU's main loop, which
    /// reads the sockets, waits while a sleeping board is parked.
    pub rx: [[AtomicU64; RX_WORDS]; 3],
    /// How many bytes of [`rx`](Self::rx) each UART gets with the grant.
    pub rx_len: [AtomicU32; 3],
}

/// Words of [`RigSide::rx`] per UART: a receive FIFO's depth (16 bytes).
pub const RX_WORDS: usize = 2;
/// Bytes the rig can hand a sleeping board's UART with one grant.
pub const RX_DIRECT: usize = RX_WORDS * 8;

/// The plugin's half (written by the plugin, read by the rig).
#[repr(C, align(64))]
#[derive(Debug)]
pub struct PluginSide {
    /// One of [`state`].
    pub state: AtomicU32,
    /// The plugin's API version as QEMU reported it at install (for diagnostics).
    pub api_version: AtomicU32,
    /// The last grant the vCPU parked for (equal to `grant_seq` once parked after it).
    pub parked_seq: AtomicU64,
    /// Guest time when parked (ns).
    pub now_ns: AtomicU64,
    /// Write position of the transmit ring.
    pub tx_head: AtomicU64,
    /// Bytes dropped because the ring was full.
    pub tx_dropped: AtomicU64,
    /// `wfi` instructions executed (each lets QEMU jump guest time without instructions).
    pub wfi_count: AtomicU64,
    /// Barrier waits that had to yield the CPU (spinning did not suffice).
    pub yields: AtomicU64,
    /// Futex word the rig sleeps on: bumped after every park.
    pub park_word: AtomicU32,
    /// The plugin sleeps on `RigSide::grant_word` (the rig must wake it).
    pub plugin_sleeping: AtomicU32,
    /// Barrier waits that ended in a futex sleep.
    pub sleeps: AtomicU64,
    /// Flag register (UARTFR) of each watched UART at the parked instruction: the rig
    /// injects a byte only if the receive FIFO is not full (else it is an overrun, as on the
    /// chip: the byte is lost).
    pub fr: [AtomicU32; 3],
    /// 1 when the plugin found the QEMU functions it needs (see the plugin's docs) to keep the
    /// clock across a `wfi` and to hand staged bytes to the UARTs: the rig may then let the
    /// board sleep, and passes the bytes due to it through [`RigSide::rx`].
    pub sleep_capable: AtomicU32,
    /// 1 when the board parked asleep (halted in `wfi`); [`wake_ns`](Self::wake_ns) then
    /// says when it wakes on its own.
    pub asleep: AtomicU32,
    /// While parked asleep: the guest's next timer deadline on the one clock (ns), when it
    /// wakes if nothing reaches it before; `u64::MAX` if it has none.
    pub wake_ns: AtomicU64,
    /// `wfi` that put the vCPU to sleep (QEMU halted it; a `wfi` with an interrupt pending
    /// does not).
    pub naps: AtomicU64,
    /// Guest time spent asleep, ns (QEMU's clock jumps, accounted by the plugin).
    pub slept_ns: AtomicU64,
    /// Timing faults the plugin saw (never expected; the rig reports them): QEMU's clock and
    /// its own apart after a sleep, or a UART without room for the bytes staged for it.
    pub clock_slips: AtomicU64,
}

/// The whole region of one node.
#[repr(C)]
#[derive(Debug)]
pub struct NodeShm {
    /// Written by the rig.
    pub rig: RigSide,
    /// Written by the plugin.
    pub plugin: PluginSide,
    /// Transmit ring, written by the plugin at `tx_head % TX_RING`, read by the rig.
    pub tx: [TxEntry; TX_RING],
}

/// Size of the region in bytes.
pub const REGION_SIZE: usize = std::mem::size_of::<NodeShm>();
