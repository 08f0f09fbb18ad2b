//! The real backend: a debug probe through probe-rs 0.32, attached with our target
//! descriptions (`targets/*.yaml`, loaded at run time).
use std::time::Duration;

use probe_rs::{
    flashing::{self, DownloadOptions, ProgressEvent, ProgressOperation},
    probe::{list::Lister, DebugProbeInfo},
    rtt::Rtt,
    MemoryInterface, Permissions, RegisterId, Session,
};

use crate::{
    error::ProbeError,
    iap::{self, HaltedCore, Reg},
    identity,
    probe::{BoardProbe, FlashProgress, FlashReport, Phase},
    selector::{self, ProbeInfo, Selector},
    Chip, FlashImage,
};

/// How long a halt may take.
const HALT_TIMEOUT: Duration = Duration::from_millis(500);
/// The Cortex-M CPUID register.
const CPUID: u64 = 0xE000_ED00;

fn info(probe: &DebugProbeInfo) -> ProbeInfo {
    ProbeInfo {
        vid: probe.vendor_id,
        pid: probe.product_id,
        serial: probe.serial_number.clone(),
        name: probe.identifier.clone(),
    }
}

/// The debug probes attached to this machine (USB: CMSIS-DAP v1/v2, ST-Link, J-Link, ...).
/// Empty when there are none; never fails.
pub fn list_probes() -> Vec<ProbeInfo> {
    Lister::new().list_all().iter().map(info).collect()
}

/// A board behind a real probe.
pub struct ProbeRsProbe {
    session: Session,
    chip: Chip,
    rtt: Option<(u64, Rtt)>,
}

impl ProbeRsProbe {
    /// Opens the probe (the only one attached, or the one `selector` names), attaches to
    /// `chip` with our target description and checks the core that answers (CPUID).
    pub fn open(selector: Option<&Selector>, chip: Chip) -> Result<Self, ProbeError> {
        let listed = Lister::new().list_all();
        let probes: Vec<ProbeInfo> = listed.iter().map(info).collect();
        let chosen = selector::select(&probes, selector)?;
        let index = probes
            .iter()
            .position(|p| p == chosen)
            .expect("select returns one of the probes");
        let probe = listed[index].open().map_err(|source| ProbeError::Open {
            probe: chosen.clone(),
            source,
        })?;
        let target = crate::target::target(chip)?;
        let session = probe
            .attach(target, Permissions::default())
            .map_err(|source| ProbeError::Attach { chip, source })?;
        let mut this = Self {
            session,
            chip,
            rtt: None,
        };
        let cpuid = this.cpuid()?;
        identity::check_core(chip, cpuid)?;
        Ok(this)
    }

    fn core_op<T>(
        &mut self,
        operation: &'static str,
        f: impl FnOnce(&mut probe_rs::Core<'_>) -> Result<T, probe_rs::Error>,
    ) -> Result<T, ProbeError> {
        let chip = self.chip;
        let mut core = core(&mut self.session, chip, operation)?;
        f(&mut core).map_err(|source| ProbeError::Core {
            operation,
            chip,
            source,
        })
    }
}

/// The session's core, or why it cannot be had.
fn core<'s>(
    session: &'s mut Session,
    chip: Chip,
    operation: &'static str,
) -> Result<probe_rs::Core<'s>, ProbeError> {
    session.core(0).map_err(|source| ProbeError::Core {
        operation,
        chip,
        source,
    })
}

fn phase(operation: ProgressOperation) -> Option<Phase> {
    match operation {
        ProgressOperation::Erase => Some(Phase::Erase),
        ProgressOperation::Program => Some(Phase::Program),
        ProgressOperation::Verify => Some(Phase::Verify),
        ProgressOperation::Fill => None,
    }
}

impl BoardProbe for ProbeRsProbe {
    fn chip(&self) -> Chip {
        self.chip
    }

    fn cpuid(&mut self) -> Result<u32, ProbeError> {
        self.core_op("reading CPUID", |core| core.read_word_32(CPUID))
    }

    fn part_id(&mut self) -> Result<u32, ProbeError> {
        self.rtt = None;
        let chip = self.chip;
        let mut core = core(&mut self.session, chip, "the part-ID call")?;
        let reset = |core: &mut probe_rs::Core<'_>| {
            core.reset_and_halt(HALT_TIMEOUT)
                .map(drop)
                .map_err(|source| ProbeError::Core {
                    operation: "reset before the part-ID call",
                    chip,
                    source,
                })
        };
        reset(&mut core)?;
        let part = iap::read_part_id(&mut IapCore {
            core: &mut core,
            chip,
        });
        // Registers and scratch RAM are the call's now: start the core afresh.
        reset(&mut core)?;
        part
    }

    fn flash(
        &mut self,
        image: &FlashImage,
        progress: &mut dyn FlashProgress,
    ) -> Result<FlashReport, ProbeError> {
        let chip = self.chip;
        if image.chip() != chip {
            return Err(ProbeError::ImageForOtherChip {
                image: image.chip(),
                probe: chip,
            });
        }
        let mut loader = self.session.target().flash_loader();
        for segment in image.segments() {
            loader
                .add_data(segment.address, &segment.data)
                .map_err(|source| ProbeError::Flash { chip, source })?;
        }
        let (mut sectors, mut pages) = (0usize, 0usize);
        let mut options = DownloadOptions::new();
        options.verify = true;
        options.progress = flashing::FlashProgress::new(|event| match event {
            ProgressEvent::AddProgressBar { operation, total } => {
                if let Some(p) = phase(operation) {
                    progress.start(p, total);
                }
            }
            ProgressEvent::Progress {
                operation, size, ..
            } => {
                match operation {
                    ProgressOperation::Erase => sectors += 1,
                    ProgressOperation::Program => pages += 1,
                    _ => {}
                }
                if let Some(p) = phase(operation) {
                    progress.advance(p, size);
                }
            }
            ProgressEvent::Finished(operation) | ProgressEvent::Failed(operation) => {
                if let Some(p) = phase(operation) {
                    progress.finish(p);
                }
            }
            _ => {}
        });
        loader
            .commit(&mut self.session, options)
            .map_err(|source| ProbeError::Flash { chip, source })?;
        self.rtt = None;
        Ok(FlashReport {
            chip,
            bytes: image.len(),
            sectors_erased: sectors,
            pages_programmed: pages,
        })
    }

    fn reset(&mut self) -> Result<(), ProbeError> {
        self.rtt = None;
        self.core_op("reset", |core| core.reset_and_halt(HALT_TIMEOUT).map(drop))
    }

    fn halt(&mut self) -> Result<(), ProbeError> {
        self.core_op("halt", |core| core.halt(HALT_TIMEOUT).map(drop))
    }

    fn reset_and_run(&mut self) -> Result<(), ProbeError> {
        self.rtt = None;
        self.core_op("reset", |core| core.reset())
    }

    fn rtt_attach(&mut self, control_block: u64) -> Result<(), ProbeError> {
        let chip = self.chip;
        let mut core = core(&mut self.session, chip, "RTT attach")?;
        let rtt =
            Rtt::attach_at(&mut core, control_block).map_err(|source| ProbeError::RttAttach {
                address: control_block,
                chip,
                source,
            })?;
        self.rtt = Some((control_block, rtt));
        Ok(())
    }

    fn rtt_read(&mut self, buf: &mut [u8]) -> Result<usize, ProbeError> {
        let chip = self.chip;
        let (address, rtt) = self.rtt.as_mut().ok_or(ProbeError::RttNotAttached)?;
        let mut core = core(&mut self.session, chip, "RTT read")?;
        let channel = rtt
            .up_channel(0)
            .ok_or(ProbeError::NoUpChannel { address: *address })?;
        channel
            .read(&mut core, buf)
            .map_err(|source| ProbeError::RttRead { chip, source })
    }
}

/// A probe-rs core as the IAP call sees it.
struct IapCore<'a, 'c> {
    core: &'a mut probe_rs::Core<'c>,
    chip: Chip,
}

impl IapCore<'_, '_> {
    fn failed(&self, operation: &'static str) -> impl FnOnce(probe_rs::Error) -> ProbeError {
        let chip = self.chip;
        move |source| ProbeError::Core {
            operation,
            chip,
            source,
        }
    }
}

impl HaltedCore for IapCore<'_, '_> {
    fn read_word(&mut self, address: u32) -> Result<u32, ProbeError> {
        let failed = self.failed("reading memory for the part-ID call");
        self.core.read_word_32(u64::from(address)).map_err(failed)
    }

    fn write_word(&mut self, address: u32, value: u32) -> Result<(), ProbeError> {
        let failed = self.failed("writing memory for the part-ID call");
        self.core
            .write_word_32(u64::from(address), value)
            .map_err(failed)
    }

    fn read_reg(&mut self, reg: Reg) -> Result<u32, ProbeError> {
        let failed = self.failed("reading a register after the part-ID call");
        self.core
            .read_core_reg::<u32>(RegisterId(reg.selector()))
            .map_err(failed)
    }

    fn write_reg(&mut self, reg: Reg, value: u32) -> Result<(), ProbeError> {
        let failed = self.failed("writing a register for the part-ID call");
        self.core
            .write_core_reg(RegisterId(reg.selector()), value)
            .map_err(failed)
    }

    fn run_until_halted(&mut self, timeout: Duration) -> Result<bool, ProbeError> {
        let failed = self.failed("running the part-ID call");
        self.core.run().map_err(failed)?;
        match self.core.wait_for_core_halted(timeout) {
            Ok(()) => Ok(true),
            Err(probe_rs::Error::Timeout) => {
                let failed = self.failed("halting after the part-ID call");
                self.core.halt(HALT_TIMEOUT).map_err(failed)?;
                Ok(false)
            }
            Err(source) => Err(self.failed("waiting for the part-ID call")(source)),
        }
    }
}
