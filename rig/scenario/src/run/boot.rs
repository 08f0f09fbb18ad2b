//! Phase 1: the QEMU boards, each parked at guest time 0 under the lockstep plugin.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rig_qemu::{BoardConfig, Firmware, LockstepIo, QemuBoard, Straps, Timing};

use super::lockstep_loop::Board;
use super::{RunError, RunOptions};
use crate::spec::{NodeSpec, Scenario};

/// How long QEMU may take to load the plugin and reach its first barrier (wall time).
const FIRST_BARRIER: Duration = Duration::from_secs(15);

/// The ELF a spec node's `firmware` names: a path as given, or an image name (`mf`) in `dir`.
pub fn resolve_firmware(dir: &Path, firmware: &str) -> PathBuf {
    if firmware.contains('/') || firmware.ends_with(".elf") {
        PathBuf::from(firmware)
    } else {
        dir.join(firmware)
    }
}

pub(super) fn say(opts: &RunOptions, msg: impl std::fmt::Display) {
    if opts.progress {
        eprintln!("rig run: {msg}");
    }
}

/// Starts every QEMU node of `scenario`. Each image is checked before anything boots.
pub(super) fn boot(scenario: &Scenario, opts: &RunOptions) -> Result<Vec<Board>, RunError> {
    let mut images = Vec::new();
    for node in &scenario.nodes {
        let NodeSpec::Qemu {
            name,
            firmware,
            address,
            jumpers,
        } = node
        else {
            continue;
        };
        let path = resolve_firmware(&opts.firmware_dir, firmware);
        let fw = Firmware::load(&path).map_err(|source| RunError::Firmware {
            node: name.clone(),
            source,
        })?;
        images.push((name.clone(), *address, *jumpers, path, Arc::new(fw)));
    }
    let mut boards = Vec::new();
    // Waiting boards sleep only when the vCPUs and the coordinator outnumber the CPUs.
    let sleep_after =
        lockstep::spin::should_sleep(images.len() + 1).then_some(lockstep::spin::YIELD_WINDOW);
    for (name, address, jumpers, path, fw) in images {
        let config = BoardConfig {
            straps: Straps {
                address_switches: address,
                jumpers,
            },
            timing: Timing::Lockstep,
            ..BoardConfig::new(name.clone())
        };
        say(
            opts,
            format!("booting {name} ({}) at address {address}", path.display()),
        );
        let mut qemu = QemuBoard::spawn(fw, &config).map_err(|source| RunError::Qemu {
            node: name.clone(),
            source,
        })?;
        let io = LockstepIo::take(&mut qemu).expect("a Lockstep board has its barrier and UARTs");
        io.port.set_sleep_after(sleep_after);
        let parked = io
            .port
            .wait_parked(|elapsed| elapsed < FIRST_BARRIER && qemu.try_exit().is_none());
        if parked.is_err() {
            let mut log = Vec::new();
            qemu.stop();
            while let Ok(l) = qemu.logs().recv_timeout(Duration::from_millis(100)) {
                log.push(l.message);
            }
            return Err(RunError::NoBarrier {
                node: name,
                secs: FIRST_BARRIER.as_secs(),
                log: log.join(" | "),
            });
        }
        boards.push(Board {
            name,
            address,
            qemu,
            io,
            lines: Default::default(),
            logs: Vec::new(),
            fate: None,
        });
    }
    Ok(boards)
}
