//! The rig's side of one node's barrier.
use std::sync::atomic::Ordering;
use std::sync::Arc;

use crate::layout::{state, TxEntry, TX_RING};
use crate::region::Region;

/// What the plugin counted of one node's run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Bytes dropped on a full transmit ring.
    pub tx_dropped: u64,
    /// `wfi` instructions executed.
    pub wfi: u64,
    /// Barrier waits that yielded the CPU.
    pub yields: u64,
    /// Barrier waits that ended in a futex sleep.
    pub sleeps: u64,
    /// `wfi` that halted the vCPU (the board slept).
    pub naps: u64,
    /// Guest time spent asleep, ns.
    pub slept_ns: u64,
    /// Timing faults the plugin saw: clocks apart after a sleep, a UART without room.
    pub clock_slips: u64,
}

/// What the rig drives of one QEMU node: grants, the barrier, the transmit ring.
#[derive(Debug)]
pub struct RigPort {
    region: Arc<Region>,
    /// The last grant's sequence number.
    seq: u64,
}

impl RigPort {
    /// Wraps a region created with [`Region::create`] (shared with whoever may need to
    /// [`release`](Region::release) the node, e.g. to stop its QEMU).
    pub fn new(region: Arc<Region>) -> RigPort {
        RigPort { region, seq: 0 }
    }

    /// The region's path, for the plugin's `shm=` argument.
    pub fn path(&self) -> String {
        self.region.path()
    }

    /// The plugin has attached (QEMU loaded it and the vCPU reached its first barrier).
    pub fn attached(&self) -> bool {
        self.region.shm().plugin.state.load(Ordering::Acquire) != state::NOT_STARTED
    }

    /// Hands `bytes` (at most [`RX_DIRECT`](crate::layout::RX_DIRECT)) to UART `uart` of a
    /// board parked asleep, with the next grant; the bytes it cannot take are returned.
    pub fn stage_rx<'a>(&mut self, uart: usize, bytes: &'a [u8]) -> &'a [u8] {
        let rig = &self.region.shm().rig;
        let have = rig.rx_len[uart].load(Ordering::Relaxed) as usize;
        let take = bytes.len().min(crate::layout::RX_DIRECT - have);
        let mut words = [0u8; crate::layout::RX_DIRECT];
        for (w, word) in rig.rx[uart].iter().enumerate() {
            words[w * 8..w * 8 + 8].copy_from_slice(&word.load(Ordering::Relaxed).to_le_bytes());
        }
        words[have..have + take].copy_from_slice(&bytes[..take]);
        for (w, word) in rig.rx[uart].iter().enumerate() {
            let v = u64::from_le_bytes(words[w * 8..w * 8 + 8].try_into().expect("8 bytes"));
            word.store(v, Ordering::Relaxed);
        }
        rig.rx_len[uart].store((have + take) as u32, Ordering::Relaxed);
        &bytes[take..]
    }

    /// Lets the vCPU run until guest time `horizon_ns`; before it resumes it synchronises with
    /// the UARTs of `sync_mask` (bit per UART) that the rig has just written to, and (parked
    /// asleep) takes the bytes staged with [`stage_rx`](Self::stage_rx).
    pub fn grant(&mut self, horizon_ns: u64, sync_mask: u32) {
        let rig = &self.region.shm().rig;
        rig.horizon_ns.store(horizon_ns, Ordering::Relaxed);
        rig.sync_mask.store(sync_mask, Ordering::Relaxed);
        self.seq += 1;
        rig.grant_seq.store(self.seq, Ordering::Release);
        self.plugin_futex().wake();
    }

    /// After the board parked again: the staged bytes were taken with the last grant.
    pub fn clear_staged(&self) {
        for len in &self.region.shm().rig.rx_len {
            len.store(0, Ordering::Relaxed);
        }
    }

    fn plugin_futex(&self) -> crate::spin::Futex<'_> {
        let shm = self.region.shm();
        crate::spin::Futex {
            word: &shm.rig.grant_word,
            sleeping: &shm.plugin.plugin_sleeping,
        }
    }

    /// Asks the plugin to read the flag register of the UARTs in `mask` at every park.
    pub fn watch_uarts(&self, mask: u32) {
        self.region
            .shm()
            .rig
            .watch_mask
            .store(mask, Ordering::Relaxed);
    }

    /// UART `uart`'s flag register at the parked instruction (when watched).
    pub fn uart_flags(&self, uart: usize) -> u32 {
        self.region.shm().plugin.fr[uart].load(Ordering::Acquire)
    }

    /// Lets both sides sleep on the futex after `after` of waiting (`None`: never sleep).
    pub fn set_sleep_after(&self, after: Option<std::time::Duration>) {
        let ns = after.map_or(0, |d| d.as_nanos().max(1) as u64);
        self.region
            .shm()
            .rig
            .sleep_after_ns
            .store(ns, Ordering::Relaxed);
    }

    /// Waits until the vCPU parks after the last grant: spins, yields, then sleeps on the
    /// region's futex. `check(elapsed)` (about every millisecond) returning `false` gives up.
    pub fn wait_parked(
        &self,
        check: impl FnMut(std::time::Duration) -> bool,
    ) -> Result<(), std::time::Duration> {
        let shm = self.region.shm();
        crate::spin::wait_or_sleep(
            || self.parked(),
            check,
            crate::spin::Futex {
                word: &shm.plugin.park_word,
                sleeping: &shm.rig.rig_sleeping,
            },
            crate::spin::sleep_after(&shm.rig.sleep_after_ns),
        )
        .map(|_| ())
    }

    /// Whether the vCPU is parked after the last grant (always true before the first).
    pub fn parked(&self) -> bool {
        let p = &self.region.shm().plugin;
        p.parked_seq.load(Ordering::Acquire) == self.seq
            && p.state.load(Ordering::Acquire) == state::PARKED
    }

    /// Guest time at which the vCPU parked (valid when [`parked`](Self::parked)).
    pub fn now_ns(&self) -> u64 {
        self.region.shm().plugin.now_ns.load(Ordering::Acquire)
    }

    /// Whether QEMU has run the plugin's exit callback.
    pub fn exited(&self) -> bool {
        self.region.shm().plugin.state.load(Ordering::Acquire) == state::EXITED
    }

    /// Moves every transmitted byte into `out` (in write order).
    pub fn drain_tx(&mut self, out: &mut Vec<TxEntry>) {
        let shm = self.region.shm();
        let head = shm.plugin.tx_head.load(Ordering::Acquire);
        let mut tail = shm.rig.tx_tail.load(Ordering::Relaxed);
        while tail < head {
            out.push(shm.tx[(tail % TX_RING as u64) as usize]);
            tail += 1;
        }
        shm.rig.tx_tail.store(tail, Ordering::Release);
    }

    /// Whether the plugin can keep the clock across a `wfi` and hand staged bytes to the
    /// UARTs (known once it attached).
    pub fn sleep_capable(&self) -> bool {
        self.region
            .shm()
            .plugin
            .sleep_capable
            .load(Ordering::Acquire)
            != 0
    }

    /// When parked asleep (in `wfi`): when the board wakes on its own (ns, `u64::MAX`:
    /// never) if nothing reaches it before; `None` when it parked running.
    pub fn asleep_until(&self) -> Option<u64> {
        let p = &self.region.shm().plugin;
        (p.asleep.load(Ordering::Acquire) != 0).then(|| p.wake_ns.load(Ordering::Relaxed))
    }

    /// Counters the plugin keeps.
    pub fn counters(&self) -> Counters {
        let p = &self.region.shm().plugin;
        Counters {
            tx_dropped: p.tx_dropped.load(Ordering::Relaxed),
            wfi: p.wfi_count.load(Ordering::Relaxed),
            yields: p.yields.load(Ordering::Relaxed),
            sleeps: p.sleeps.load(Ordering::Relaxed),
            naps: p.naps.load(Ordering::Relaxed),
            slept_ns: p.slept_ns.load(Ordering::Relaxed),
            clock_slips: p.clock_slips.load(Ordering::Relaxed),
        }
    }

    /// Stops the plugin from waiting for grants: see [`Region::release`].
    pub fn release(&self) {
        self.region.release();
    }
}
