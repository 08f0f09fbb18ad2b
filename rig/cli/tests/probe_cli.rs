//! `rig flash`, `rig rtt`, `rig bench list` and `rig probe gen-target` on this machine, which
//! has no debug probe: the errors a user meets without one, and the checks that refuse a wrong
//! image before a probe is looked for. (Never flashes: every image that passes the checks is
//! given a `--probe` that matches no probe, or runs only when `rig bench list` sees none.)
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn built(relative: &str, recipe: &str) -> String {
    let path = root().join(relative);
    assert!(
        path.exists(),
        "{} is missing: build it with `{recipe}` (`just test` does)",
        path.display()
    );
    path.display().to_string()
}

fn lpc(board: &str) -> String {
    built(
        &format!("firmware/target/lpc/thumbv7m-none-eabi/release/{board}"),
        "just firmware-lpc",
    )
}

fn qemu(board: &str) -> String {
    built(
        &format!("firmware/target/thumbv7m-none-eabi/release/{board}"),
        "just firmware",
    )
}

/// Exit code, stdout, stderr.
fn rig(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .output()
        .expect("rig runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn probes_attached() -> bool {
    let (code, stdout, _) = rig(&["bench", "list"]);
    assert_eq!(code, 0);
    let section = stdout
        .split("debug probes:")
        .nth(1)
        .expect("a debug probes section");
    !section.trim_start().starts_with("none")
}

#[test]
fn bench_list_says_there_is_no_probe_and_succeeds() {
    let (code, stdout, stderr) = rig(&["bench", "list"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("serial ports:"), "{stdout}");
    assert!(stdout.contains("debug probes:"), "{stdout}");
    if !probes_attached() {
        assert!(stdout.contains("debug probes:\n  none"), "{stdout}");
    }
}

#[test]
fn a_qemu_image_is_refused_for_an_lpc_chip_before_any_probe_is_looked_for() {
    for chip in ["lpc1769", "lpc1347"] {
        let (code, _, stderr) = rig(&["flash", &qemu("mf"), "--chip", chip]);
        assert_ne!(code, 0);
        assert!(stderr.contains("lm3s6965 (QEMU)"), "{stderr}");
        assert!(
            stderr.contains(&format!("not the {}", chip.to_uppercase())),
            "{stderr}"
        );
        assert!(
            !stderr.contains("debug probe"),
            "checked before the probe: {stderr}"
        );
    }
}

#[test]
fn an_lpc_image_for_the_other_chip_or_board_is_refused_before_any_probe_is_looked_for() {
    let (code, _, stderr) = rig(&["flash", &lpc("mf"), "--chip", "lpc1347"]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("built for the LPC1769 chip, not the LPC1347"),
        "{stderr}"
    );
    assert!(!stderr.contains("debug probe"), "{stderr}");
    let (code, _, stderr) = rig(&["flash", &lpc("mf"), "--chip", "lpc1769", "--board", "ia"]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("the MF board's image, not the IA board's"),
        "{stderr}"
    );
    let (code, _, stderr) = rig(&[
        "flash",
        &lpc("power"),
        "--chip",
        "lpc1769",
        "--board",
        "power",
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("pass --chip lpc1347"), "{stderr}");
}

#[test]
fn a_good_image_without_a_probe_fails_saying_no_probe_is_attached() {
    // A selector that matches no probe: never flashes, whatever is plugged in.
    let (code, _, stderr) = rig(&[
        "flash",
        &lpc("mf"),
        "--chip",
        "lpc1769",
        "--board",
        "mf",
        "--probe",
        "ffff:ffff:rig-test",
    ]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("no debug probe is attached")
            || stderr.contains("no attached debug probe is ffff:ffff:rig-test"),
        "{stderr}"
    );
    if !probes_attached() {
        let (code, _, stderr) = rig(&["flash", &lpc("power"), "--chip", "lpc1347"]);
        assert_ne!(code, 0);
        assert!(
            stderr.contains("no debug probe is attached: plug in"),
            "{stderr}"
        );
        let (code, _, stderr) = rig(&["rtt", &lpc("mf")]);
        assert_ne!(code, 0);
        assert!(stderr.contains("no debug probe is attached"), "{stderr}");
        for args in [
            &["probe", "identify", "--chip", "lpc1769"][..],
            &["probe", "reset", "--chip", "lpc1769", "--halt"],
            &["probe", "halt", "--chip", "lpc1347"],
        ] {
            let (code, _, stderr) = rig(args);
            assert_ne!(code, 0, "{args:?}");
            assert!(
                stderr.contains("no debug probe is attached"),
                "{args:?}: {stderr}"
            );
        }
    }
}

#[test]
fn bad_arguments_name_what_is_accepted() {
    let (code, _, stderr) = rig(&["flash", &lpc("mf"), "--chip", "lpc1768"]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("lpc1769") && stderr.contains("lpc1347"),
        "{stderr}"
    );
    let (code, _, stderr) = rig(&[
        "flash",
        &lpc("mf"),
        "--chip",
        "lpc1769",
        "--probe",
        "stlink",
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("VID:PID[:SERIAL]"), "{stderr}");
    let (code, _, stderr) = rig(&["flash", "/nonexistent/mf", "--chip", "lpc1769"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("cannot read /nonexistent/mf"), "{stderr}");
}

#[test]
fn rtt_on_a_qemu_image_is_refused_naming_the_missing_control_block() {
    let (code, _, stderr) = rig(&["rtt", &qemu("mf")]);
    assert_ne!(code, 0);
    assert!(stderr.contains("_SEGGER_RTT"), "{stderr}");
    assert!(!stderr.contains("debug probe"), "{stderr}");
}

#[test]
fn gen_target_prints_the_checked_in_description() {
    for (chip, algo, family) in [
        ("lpc1769", "lpc17xx_512", "LPC17xx"),
        ("lpc1347", "lpc13xx_64", "LPC13xx"),
    ] {
        let elf = built(
            &format!("firmware/target/flash-algo/thumbv7m-none-eabi/release/{algo}"),
            "just flash-algos",
        );
        let (code, stdout, stderr) = rig(&["probe", "gen-target", "--chip", chip, "--algo", &elf]);
        assert_eq!(code, 0, "{stderr}");
        let checked_in =
            std::fs::read_to_string(root().join(format!("rig/probe/targets/{family}.yaml")))
                .unwrap();
        assert_eq!(stdout, checked_in, "{family}");
    }
}
