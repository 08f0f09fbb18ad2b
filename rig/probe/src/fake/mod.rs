//! A probe without hardware, behind the same [`BoardProbe`] trait as the real one: it keeps
//! the flash as a memory map (address → byte, erased = 0xFF, by the chip's sectors), counts
//! resets and halts, answers the part-ID call through a [`FakeCore`] with a boot ROM, and
//! serves RTT up-channel 0 from a byte buffer.
use std::collections::BTreeMap;

mod core;

pub use self::core::FakeCore;
use crate::{
    error::ProbeError,
    iap, identity,
    probe::{BoardProbe, FlashProgress, FlashReport, Phase},
    Chip, FlashImage, MemoryLayout,
};

/// The core operations a [`FakeProbe`] was asked for, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    /// `reset` (reset, halted).
    Reset,
    /// `halt`.
    Halt,
    /// `reset_and_run`.
    ResetAndRun,
    /// `flash`.
    Flash,
    /// `rtt_attach`.
    RttAttach,
    /// `part_id` (reset, the ROM's part-ID call, reset).
    PartId,
}

/// A fake board behind a fake probe.
pub struct FakeProbe {
    chip: Chip,
    cpuid: u32,
    layout: MemoryLayout,
    sectors: Vec<std::ops::Range<u64>>,
    page_size: u64,
    flash: BTreeMap<u64, u8>,
    calls: Vec<Call>,
    rtt_control_block: Option<u64>,
    rtt_up: Vec<u8>,
    rtt_at: usize,
    rtt_chunk: usize,
    rtt_lost: bool,
    core: FakeCore,
}

/// Cortex-M3 r2p0, what an LPC1769 answers.
pub const CORTEX_M3_CPUID: u32 = 0x412F_C230;

impl FakeProbe {
    /// A fake `chip` with erased flash, a Cortex-M3 core and an empty RTT buffer; the flash
    /// geometry (sectors, page size) comes from the chip's target description.
    pub fn new(chip: Chip) -> Result<Self, ProbeError> {
        let target = crate::target::target(chip)?;
        let layout = MemoryLayout::from_target(&target);
        let algo = target
            .flash_algorithms
            .first()
            .expect("every target description of ours has its flash algorithm");
        let props = &algo.flash_properties;
        let mut sectors = Vec::new();
        for (i, group) in props.sectors.iter().enumerate() {
            let start = props.address_range.start + group.address;
            let end = props
                .sectors
                .get(i + 1)
                .map_or(props.address_range.end, |next| {
                    props.address_range.start + next.address
                });
            let mut at = start;
            while at < end {
                sectors.push(at..at + group.size);
                at += group.size;
            }
        }
        let core = FakeCore::new(Some(identity::part_id(chip)), sram(&layout));
        Ok(Self {
            chip,
            cpuid: CORTEX_M3_CPUID,
            layout,
            sectors,
            page_size: u64::from(props.page_size),
            flash: BTreeMap::new(),
            calls: Vec::new(),
            rtt_control_block: None,
            rtt_up: Vec::new(),
            rtt_at: 0,
            rtt_chunk: 64,
            rtt_lost: false,
            core,
        })
    }

    /// Makes the fake silicon another part: its boot ROM answers `part_id`.
    pub fn with_part_id(mut self, part_id: u32) -> Self {
        self.core = FakeCore::new(Some(part_id), sram(&self.layout));
        self
    }

    /// Makes the fake silicon a chip without an NXP boot ROM (the part-ID call runs away).
    pub fn without_boot_rom(mut self) -> Self {
        self.core = FakeCore::new(None, sram(&self.layout));
        self
    }

    /// The fake core behind the probe.
    pub fn core(&self) -> &FakeCore {
        &self.core
    }

    /// Makes the fake core answer `cpuid` (another core than the chip's, for wrong-chip tests).
    pub fn with_cpuid(mut self, cpuid: u32) -> Self {
        self.cpuid = cpuid;
        self
    }

    /// Serves `bytes` on RTT up-channel 0, `chunk` bytes at most per read.
    pub fn with_rtt(mut self, bytes: Vec<u8>, chunk: usize) -> Self {
        self.rtt_up = bytes;
        self.rtt_chunk = chunk.max(1);
        self
    }

    /// Makes the probe go away once the RTT bytes are served: the next read fails as a probe
    /// unplugged mid-run does.
    pub fn with_rtt_lost_at_end(mut self) -> Self {
        self.rtt_lost = true;
        self
    }

    /// The byte at `address` in flash (0xFF when erased or never written).
    pub fn flash_byte(&self, address: u64) -> u8 {
        self.flash.get(&address).copied().unwrap_or(0xFF)
    }

    /// `len` bytes of flash from `address`.
    pub fn read_flash(&self, address: u64, len: usize) -> Vec<u8> {
        (address..address + len as u64)
            .map(|a| self.flash_byte(a))
            .collect()
    }

    /// The programmed (non-erased) flash as a memory map.
    pub fn flash_map(&self) -> &BTreeMap<u64, u8> {
        &self.flash
    }

    /// The core operations asked for, in order.
    pub fn calls(&self) -> &[Call] {
        &self.calls
    }

    /// Where `rtt_attach` was pointed.
    pub fn rtt_control_block(&self) -> Option<u64> {
        self.rtt_control_block
    }

    fn sector_of(&self, address: u64) -> Option<std::ops::Range<u64>> {
        self.sectors.iter().find(|s| s.contains(&address)).cloned()
    }
}

impl BoardProbe for FakeProbe {
    fn chip(&self) -> Chip {
        self.chip
    }

    fn cpuid(&mut self) -> Result<u32, ProbeError> {
        Ok(self.cpuid)
    }

    fn part_id(&mut self) -> Result<u32, ProbeError> {
        self.calls.push(Call::PartId);
        iap::read_part_id(&mut self.core)
    }

    fn flash(
        &mut self,
        image: &FlashImage,
        progress: &mut dyn FlashProgress,
    ) -> Result<FlashReport, ProbeError> {
        if image.chip() != self.chip {
            return Err(ProbeError::ImageForOtherChip {
                image: image.chip(),
                probe: self.chip,
            });
        }
        identity::check_core(self.chip, self.cpuid)?;
        self.calls.push(Call::Flash);
        // The sectors the image touches, erased whole (as the flash algorithm does).
        let mut erase: Vec<std::ops::Range<u64>> = Vec::new();
        for segment in image.segments() {
            let mut at = segment.address;
            while at < segment.range().end {
                let sector = self
                    .sector_of(at)
                    .expect("a checked image lies in the chip's flash");
                at = sector.end;
                if !erase.contains(&sector) {
                    erase.push(sector);
                }
            }
        }
        let erase_bytes = erase.iter().map(|s| s.end - s.start).sum();
        progress.start(Phase::Erase, Some(erase_bytes));
        for sector in &erase {
            let keys: Vec<u64> = self.flash.range(sector.clone()).map(|(&a, _)| a).collect();
            for a in keys {
                self.flash.remove(&a);
            }
            progress.advance(Phase::Erase, sector.end - sector.start);
        }
        progress.finish(Phase::Erase);
        // Whole pages, padded with the erased value, as probe-rs hands them to the algorithm.
        let mut pages: BTreeMap<u64, Vec<u8>> = BTreeMap::new();
        for segment in image.segments() {
            for (i, &byte) in segment.data.iter().enumerate() {
                let address = segment.address + i as u64;
                let page = address - address % self.page_size;
                let buf = pages
                    .entry(page)
                    .or_insert_with(|| vec![0xFF; self.page_size as usize]);
                buf[(address - page) as usize] = byte;
            }
        }
        progress.start(Phase::Program, Some(pages.len() as u64 * self.page_size));
        for (page, data) in &pages {
            for (i, &byte) in data.iter().enumerate() {
                if byte != 0xFF {
                    self.flash.insert(page + i as u64, byte);
                }
            }
            progress.advance(Phase::Program, self.page_size);
        }
        progress.finish(Phase::Program);
        Ok(FlashReport {
            chip: self.chip,
            bytes: image.len(),
            sectors_erased: erase.len(),
            pages_programmed: pages.len(),
        })
    }

    fn reset(&mut self) -> Result<(), ProbeError> {
        self.calls.push(Call::Reset);
        Ok(())
    }

    fn halt(&mut self) -> Result<(), ProbeError> {
        self.calls.push(Call::Halt);
        Ok(())
    }

    fn reset_and_run(&mut self) -> Result<(), ProbeError> {
        self.calls.push(Call::ResetAndRun);
        Ok(())
    }

    fn rtt_attach(&mut self, control_block: u64) -> Result<(), ProbeError> {
        self.calls.push(Call::RttAttach);
        if !self.layout.in_ram(&(control_block..control_block + 1)) {
            return Err(ProbeError::NoUpChannel {
                address: control_block,
            });
        }
        self.rtt_control_block = Some(control_block);
        Ok(())
    }

    fn rtt_read(&mut self, buf: &mut [u8]) -> Result<usize, ProbeError> {
        if self.rtt_control_block.is_none() {
            return Err(ProbeError::RttNotAttached);
        }
        if self.rtt_lost && self.rtt_at == self.rtt_up.len() {
            return Err(ProbeError::NoProbe);
        }
        let n = (self.rtt_up.len() - self.rtt_at)
            .min(buf.len())
            .min(self.rtt_chunk);
        buf[..n].copy_from_slice(&self.rtt_up[self.rtt_at..self.rtt_at + n]);
        self.rtt_at += n;
        Ok(n)
    }
}

/// The SRAM block at 0x1000_0000 of a chip's layout (the one the part-ID call uses).
fn sram(layout: &MemoryLayout) -> std::ops::Range<u32> {
    let block = layout
        .ram
        .iter()
        .find(|r| r.contains(&u64::from(iap::SCRATCH)))
        .expect("both chips have SRAM at 0x1000_0000");
    block.start as u32..block.end as u32
}
