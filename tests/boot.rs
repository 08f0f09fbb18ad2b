//! Each board image boots in QEMU and reports its kind, bus address and version, decoded
//! from defmt by the rig; MF boards take the address the rig sets over the I/O link.
use std::time::Duration;

use hil_suites::{firmware, firmware_version, wait_for_line};
use rig_qemu::{BoardConfig, QemuBoard, Straps};

const BOOT_TIMEOUT: Duration = Duration::from_secs(20);

fn boot_line(elf: &str, straps: Straps) -> String {
    let config = BoardConfig {
        straps,
        ..BoardConfig::new(format!("test-{elf}"))
    };
    let mut board = QemuBoard::spawn(firmware(elf), &config).expect("QEMU starts");
    board.drain_untaken_uarts();
    let (line, seen) = wait_for_line(&board, BOOT_TIMEOUT, |l| l.message.starts_with("boot "));
    let run_dir = board.run_dir().to_path_buf();
    let pid = board.pid();
    drop(board);
    // Nothing left behind: no QEMU process, no run directory with its sockets.
    assert!(!run_dir.exists(), "run directory {run_dir:?} left behind");
    // SAFETY: kill with signal 0 only checks whether the pid exists.
    let alive = unsafe { libc_kill(pid as i32, 0) } == 0;
    assert!(!alive, "QEMU pid {pid} still running");
    let line = line.unwrap_or_else(|| panic!("no boot line from {elf}; saw {seen:#?}"));
    assert!(
        line.guest_us.is_some(),
        "boot line has a timestamp: {line:?}"
    );
    line.message
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

fn straps(address: u8) -> Straps {
    Straps {
        address_switches: address,
        jumpers: 0,
    }
}

#[test]
fn ia_boots_and_reports_itself() {
    let msg = boot_line("ia", Straps::default());
    let want = format!("boot board=IA address=0 version={}", firmware_version());
    assert!(msg.starts_with(&want), "{msg:?} should start with {want:?}");
}

#[test]
fn power_boots_and_reports_itself() {
    let msg = boot_line("power", Straps::default());
    let want = format!("boot board=POWER address=16 version={}", firmware_version());
    assert!(msg.starts_with(&want), "{msg:?} should start with {want:?}");
}

#[test]
fn mf_takes_its_address_from_the_rig_address_2() {
    let msg = boot_line("mf", straps(2));
    let want = format!("boot board=MF address=2 version={}", firmware_version());
    assert!(msg.starts_with(&want), "{msg:?} should start with {want:?}");
}

#[test]
fn mf_takes_its_address_from_the_rig_address_13() {
    let msg = boot_line("mf", straps(13));
    let want = format!("boot board=MF address=13 version={}", firmware_version());
    assert!(msg.starts_with(&want), "{msg:?} should start with {want:?}");
}
