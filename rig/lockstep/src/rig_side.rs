//! The rig's side of one node's barrier.
use std::sync::atomic::Ordering;
use std::sync::Arc;

use crate::layout::{state, TxEntry, TX_RING};
use crate::region::Region;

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

    /// Lets the vCPU run until guest time `horizon_ns`; before it resumes it synchronises with
    /// the UARTs of `sync_mask` (bit per UART) that the rig has just written to.
    pub fn grant(&mut self, horizon_ns: u64, sync_mask: u32) {
        let rig = &self.region.shm().rig;
        rig.horizon_ns.store(horizon_ns, Ordering::Relaxed);
        rig.sync_mask.store(sync_mask, Ordering::Relaxed);
        self.seq += 1;
        rig.grant_seq.store(self.seq, Ordering::Release);
        self.plugin_futex().wake();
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

    /// Counters the plugin keeps: (bytes dropped on a full ring, `wfi` executed, barrier
    /// waits that yielded, barrier waits that slept).
    pub fn counters(&self) -> (u64, u64, u64, u64) {
        let p = &self.region.shm().plugin;
        (
            p.tx_dropped.load(Ordering::Relaxed),
            p.wfi_count.load(Ordering::Relaxed),
            p.yields.load(Ordering::Relaxed),
            p.sleeps.load(Ordering::Relaxed),
        )
    }

    /// Stops the plugin from waiting for grants: see [`Region::release`].
    pub fn release(&self) {
        self.region.release();
    }
}
