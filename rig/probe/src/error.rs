//! What can go wrong between the rig and a board behind a probe.
use crate::{selector::ProbeInfo, target::TargetError, Chip, Selector};

fn list(probes: &[ProbeInfo]) -> String {
    probes
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

/// A probe operation that failed, with its cause and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    /// No probe at all.
    #[error("no debug probe is attached: plug in a CMSIS-DAP, ST-Link or J-Link probe wired to the board's SWD header (rig bench list shows what this machine sees; on Linux the probe's udev rules must give you access)")]
    NoProbe,
    /// Several probes and none selected (or the selection matches several).
    #[error("{} debug probes are attached ({}): choose one with --probe VID:PID[:SERIAL]", attached.len(), list(attached))]
    SeveralProbes { attached: Vec<ProbeInfo> },
    /// `--probe` matches no attached probe.
    #[error("no attached debug probe is {selector} (attached: {}): check --probe against rig bench list", list(attached))]
    ProbeNotFound {
        selector: Selector,
        attached: Vec<ProbeInfo>,
    },
    /// probe-rs cannot open the probe.
    #[error("cannot open the debug probe {probe}: {source} (is another program, e.g. probe-rs or openocd, using it?)")]
    Open {
        probe: ProbeInfo,
        #[source]
        source: probe_rs::probe::DebugProbeError,
    },
    /// The target description is unusable.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// The probe does not reach a core as this chip.
    #[error("cannot attach to the {chip} through the probe: {source} (is the board powered, the SWD cable on, and the chip the one --chip names?)")]
    Attach {
        chip: Chip,
        #[source]
        source: probe_rs::Error,
    },
    /// The core that answers cannot be the expected chip.
    #[error("the probe reaches a {found}, not the {expected}'s Cortex-M3: the probe is wired to another board; connect it to the {expected} board or pass the right --chip")]
    WrongChip { expected: Chip, found: String },
    /// The silicon behind the probe is another part.
    #[error("the probe reaches an {found}, not an {expected}: the probe is wired to another board; connect it to the {expected} board or pass the right --chip")]
    WrongPart { expected: Chip, found: String },
    /// The boot ROM's part-ID call did not come back.
    #[error("the chip behind the probe did not return from the boot ROM's part-ID call ({}, pc {pc:#010x}): it is not an NXP LPC17xx/LPC13xx, or its code read protection (CRP) shuts the debugger out", if *halted { "halted elsewhere" } else { "still running after 100 ms" })]
    NoIapReturn { halted: bool, pc: u32 },
    /// The boot ROM refused the part-ID call.
    #[error("the boot ROM refused the part-ID call (IAP status {status}): not an NXP LPC17xx/LPC13xx boot ROM")]
    IapStatus { status: u32 },
    /// An image checked for one chip, handed to a probe attached as another.
    #[error("the image was checked for the {image}, but the probe is attached as the {probe}: pass --chip {}", image.arg())]
    ImageForOtherChip { image: Chip, probe: Chip },
    /// A core operation failed.
    #[error("{operation} failed on the {chip}: {source}")]
    Core {
        operation: &'static str,
        chip: Chip,
        #[source]
        source: probe_rs::Error,
    },
    /// Flashing failed.
    #[error("flashing the {chip} failed: {source}")]
    Flash {
        chip: Chip,
        #[source]
        source: probe_rs::flashing::FlashError,
    },
    /// The image does not log over RTT.
    #[error("{path} has no RTT control block (_SEGGER_RTT): a QEMU image logs over semihosting; pass an LPC image (just firmware-lpc)")]
    NoRtt { path: std::path::PathBuf },
    /// No RTT control block where the image says.
    #[error("no RTT control block at {address:#010x} on the {chip}: {source} (is the image running on the board the one given? flash it first with rig flash)")]
    RttAttach {
        address: u64,
        chip: Chip,
        #[source]
        source: probe_rs::rtt::Error,
    },
    /// Reading RTT failed.
    #[error("reading RTT on the {chip} failed: {source}")]
    RttRead {
        chip: Chip,
        #[source]
        source: probe_rs::rtt::Error,
    },
    /// `rtt_read` before `rtt_attach`.
    #[error("RTT read before attaching to the control block (call rtt_attach first)")]
    RttNotAttached,
    /// The control block has no up-channel 0 (defmt's).
    #[error("the RTT control block at {address:#010x} has no up-channel 0 (defmt-rtt's)")]
    NoUpChannel { address: u64 },
}
