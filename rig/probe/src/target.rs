//! The target descriptions, loaded at run time into a probe-rs registry (probe-rs 0.32 ships
//! no LPC17xx/LPC13xx), and the memory layout the ELF checks hold images to.
use std::ops::Range;

use probe_rs::config::{MemoryRegion, Registry, RegistryError, Target};

use crate::Chip;

/// A target description that probe-rs refuses.
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// The YAML does not load (a broken `targets/*.yaml`: regenerate it).
    #[error("the {family} target description does not load into probe-rs (regenerate it: just bless): {source}")]
    Load {
        family: &'static str,
        #[source]
        source: RegistryError,
    },
    /// The family loads but has no variant of this name.
    #[error("the {family} target description has no chip {chip}: {source}")]
    NoChip {
        family: &'static str,
        chip: Chip,
        #[source]
        source: RegistryError,
    },
}

/// A registry holding our target families (and no built-in ones).
pub fn registry() -> Result<Registry, TargetError> {
    let mut registry = Registry::new();
    for chip in [Chip::Lpc1769, Chip::Lpc1347] {
        registry
            .add_target_family_from_yaml(chip.target_yaml())
            .map_err(|source| TargetError::Load {
                family: chip.family(),
                source,
            })?;
    }
    Ok(registry)
}

/// The probe-rs target of `chip`, from our descriptions.
pub fn target(chip: Chip) -> Result<Target, TargetError> {
    registry()?
        .get_target_by_name(chip.name())
        .map_err(|source| TargetError::NoChip {
            family: chip.family(),
            chip,
            source,
        })
}

/// Where a chip has flash and RAM, from its target description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryLayout {
    /// The flash (non-volatile) regions.
    pub flash: Vec<Range<u64>>,
    /// The RAM regions.
    pub ram: Vec<Range<u64>>,
}

impl MemoryLayout {
    /// The layout of `chip`'s target description.
    pub fn of(chip: Chip) -> Result<Self, TargetError> {
        Ok(Self::from_target(&target(chip)?))
    }

    /// The layout of a probe-rs target.
    pub fn from_target(target: &Target) -> Self {
        let mut flash = Vec::new();
        let mut ram = Vec::new();
        for region in &target.memory_map {
            match region {
                MemoryRegion::Nvm(r) => flash.push(r.range.clone()),
                MemoryRegion::Ram(r) => ram.push(r.range.clone()),
                MemoryRegion::Generic(_) => {}
            }
        }
        Self { flash, ram }
    }

    /// Whether `range` lies inside one flash region.
    pub fn in_flash(&self, range: &Range<u64>) -> bool {
        inside(&self.flash, range)
    }

    /// Whether `range` lies inside one RAM region.
    pub fn in_ram(&self, range: &Range<u64>) -> bool {
        inside(&self.ram, range)
    }
}

fn inside(regions: &[Range<u64>], range: &Range<u64>) -> bool {
    regions
        .iter()
        .any(|r| r.start <= range.start && range.end <= r.end)
}
