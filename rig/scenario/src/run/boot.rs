//! Phase 1: the boards of the lockstep, each parked at time 0: a QEMU guest under the lockstep
//! plugin for every QEMU node of the spec ([`super::qemu_board`]), the board's own logic for
//! every native node ([`super::native`]).
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rig_qemu::{Firmware, Straps};

use super::board::Seat;
use super::error::RunError;
use super::native::ia::NativeIa;
use super::native::mf::NativeMf;
use super::native::power::NativePower;
use super::options::RunOptions;
use super::qemu_board::{BootError, LockstepQemu, FIRST_BARRIER};
use crate::spec::{NodeSpec, Scenario};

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
pub(super) fn boot(scenario: &Scenario, opts: &RunOptions) -> Result<Vec<Seat>, RunError> {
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
    let mut seats = Vec::new();
    // Waiting boards sleep only when the vCPUs and the coordinator outnumber the CPUs.
    let sleep_after =
        lockstep::spin::should_sleep(images.len() + 1).then_some(lockstep::spin::YIELD_WINDOW);
    for (name, address, jumpers, path, fw) in images {
        say(
            opts,
            format!("booting {name} ({}) at address {address}", path.display()),
        );
        let straps = Straps {
            address_switches: address,
            jumpers,
        };
        let wfi = opts.idle == super::options::Idle::Wfi;
        let board =
            LockstepQemu::boot(&name, straps, fw, sleep_after, wfi).map_err(|e| match e {
                BootError::Qemu(source) => RunError::Qemu {
                    node: name.clone(),
                    source,
                },
                BootError::NoBarrier(log) => RunError::NoBarrier {
                    node: name.clone(),
                    secs: FIRST_BARRIER.as_secs(),
                    log,
                },
            })?;
        if wfi && !super::board::Board::sleeps(&board) {
            tracing::warn!(
                board = %name,
                "this QEMU cannot follow a sleep (see the plugin's message): the board idles by polling"
            );
        }
        seats.push(Seat::new(Box::new(board)));
    }
    for node in &scenario.nodes {
        // The spec checked `board` (mf, power or ia), its address and that the delay is there.
        if let NodeSpec::Native {
            name,
            board,
            address,
            answer_delay_us: Some(answer_delay_us),
        } = node
        {
            say(
                opts,
                format!("starting {name} (native {board}) at address {address}"),
            );
            let (delay, bus, aux) = (
                answer_delay_us * 1000,
                scenario.bus.baud,
                super::setup::AUX_BAUD,
            );
            seats.push(Seat::new(match board.as_str() {
                "power" => Box::new(NativePower::new(name, delay, bus, aux)),
                "ia" => Box::new(NativeIa::new(name, delay, bus, aux)),
                _ => Box::new(NativeMf::new(name, *address, delay, bus, aux)),
            }));
        }
    }
    Ok(seats)
}
