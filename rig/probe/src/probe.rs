//! The probe backend's interface: what the rig does to a board through a debug probe.
//! Object-safe (the runner holds a `Box<dyn BoardProbe>`); [`ProbeRsProbe`](crate::ProbeRsProbe)
//! drives a real probe, [`FakeProbe`](crate::FakeProbe) stands in for one in tests.
use crate::{error::ProbeError, Chip, FlashImage};

/// A flashing phase, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// Erasing sectors.
    Erase,
    /// Programming pages.
    Program,
    /// Reading back to compare.
    Verify,
}

/// Receives flashing progress (the CLI draws indicatif bars from it).
pub trait FlashProgress {
    /// A phase begins; `total` bytes when known.
    fn start(&mut self, phase: Phase, total: Option<u64>);
    /// `bytes` more of the phase are done.
    fn advance(&mut self, phase: Phase, bytes: u64);
    /// The phase is over.
    fn finish(&mut self, phase: Phase);
}

/// Progress nobody watches.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl FlashProgress for NoProgress {
    fn start(&mut self, _: Phase, _: Option<u64>) {}
    fn advance(&mut self, _: Phase, _: u64) {}
    fn finish(&mut self, _: Phase) {}
}

/// What a flash did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlashReport {
    /// The chip written.
    pub chip: Chip,
    /// Bytes of the image written (all segments).
    pub bytes: u64,
    /// Sectors erased.
    pub sectors_erased: usize,
    /// Pages programmed.
    pub pages_programmed: usize,
}

/// A board behind a debug probe.
pub trait BoardProbe {
    /// The chip the probe was attached as.
    fn chip(&self) -> Chip;

    /// The core's CPUID register (0xE000_ED00): which core answers on the probe.
    fn cpuid(&mut self) -> Result<u32, ProbeError>;

    /// The part ID the chip's boot ROM answers (IAP command 54, [`crate::iap`]): resets the
    /// core, calls the ROM with it halted, and leaves it halted at the reset vector.
    fn part_id(&mut self) -> Result<u32, ProbeError>;

    /// Erases what `image` covers and writes it (an image checked for this probe's chip).
    fn flash(
        &mut self,
        image: &FlashImage,
        progress: &mut dyn FlashProgress,
    ) -> Result<FlashReport, ProbeError>;

    /// Resets the core and keeps it halted at the reset vector.
    fn reset(&mut self) -> Result<(), ProbeError>;

    /// Halts the core where it is.
    fn halt(&mut self) -> Result<(), ProbeError>;

    /// Resets the core and lets it run.
    fn reset_and_run(&mut self) -> Result<(), ProbeError>;

    /// Attaches to the RTT control block at `control_block` (the image's `_SEGGER_RTT`).
    fn rtt_attach(&mut self, control_block: u64) -> Result<(), ProbeError>;

    /// Reads what the firmware wrote to RTT up-channel 0 (defmt) since the last read; 0 when
    /// nothing is new.
    fn rtt_read(&mut self, buf: &mut [u8]) -> Result<usize, ProbeError>;
}
