//! `rig qemu` on bad input prints one clear line naming the cause and the fix, and exits
//! non-zero.
use std::path::{Path, PathBuf};
use std::process::Command;

fn rig(args: &[&std::ffi::OsStr], path_env: Option<&str>) -> (i32, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rig"));
    cmd.args(args);
    if let Some(path) = path_env {
        cmd.env("PATH", path);
    }
    let out = cmd.output().expect("rig runs");
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    (out.status.code().unwrap_or(-1), stderr)
}

fn qemu(elf: &Path) -> (i32, String) {
    rig(&["qemu".as_ref(), elf.as_os_str()], None)
}

fn assert_one_clear_line(code: i32, stderr: &str, cause: &str, fix: &str) {
    assert_ne!(code, 0, "must fail: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line, got: {stderr}");
    assert!(stderr.starts_with("rig: error: "), "{stderr}");
    assert!(
        stderr.contains(cause),
        "names the cause {cause:?}: {stderr}"
    );
    assert!(stderr.contains(fix), "names the fix {fix:?}: {stderr}");
}

#[test]
fn missing_file() {
    let (code, err) = qemu(Path::new("/nonexistent/mf"));
    assert_one_clear_line(
        code,
        &err,
        "cannot read firmware /nonexistent/mf",
        "just firmware",
    );
}

#[test]
fn not_an_elf() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mf.bin");
    std::fs::write(&path, b"\x00\x01\x02 not an elf").unwrap();
    let (code, err) = qemu(&path);
    assert_one_clear_line(code, &err, "is not an ELF file", "board binary");
}

#[test]
fn elf_for_another_architecture() {
    // The test binary itself is an x86-64 ELF.
    let me = std::env::current_exe().unwrap();
    let (code, err) = qemu(&me);
    assert_one_clear_line(code, &err, "X86_64", "thumbv7m-none-eabi");
}

fn arm_elf_without_defmt(dir: &Path) -> PathBuf {
    use object::write::Object;
    use object::{Architecture, BinaryFormat, Endianness, SectionKind};
    let mut obj = Object::new(BinaryFormat::Elf, Architecture::Arm, Endianness::Little);
    let text = obj.add_section(Vec::new(), b".text".to_vec(), SectionKind::Text);
    obj.append_section_data(text, &[0x70, 0x47], 2); // bx lr
    let path = dir.join("no-defmt.elf");
    std::fs::write(&path, obj.write().unwrap()).unwrap();
    path
}

#[test]
fn elf_without_defmt_section() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = qemu(&arm_elf_without_defmt(dir.path()));
    assert_one_clear_line(code, &err, "has no .defmt section", "-Tdefmt.x");
}

#[test]
fn qemu_missing() {
    let elf = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../firmware/target/thumbv7m-none-eabi/release/mf");
    assert!(
        elf.exists(),
        "needs the QEMU images: run `just firmware` first"
    );
    let empty = tempfile::tempdir().unwrap();
    let (code, err) = rig(
        &["qemu".as_ref(), elf.as_os_str()],
        Some(empty.path().to_str().unwrap()),
    );
    assert_one_clear_line(
        code,
        &err,
        "qemu-system-arm not found",
        "apt-get install qemu-system-arm",
    );
}

/// A directory holding a fake `qemu-system-arm` that prints `version` for `--version` and
/// otherwise fails with `complaint` on stderr.
fn fake_qemu(version: &str, complaint: &str) -> tempfile::TempDir {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("qemu-system-arm");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\nif [ \"$1\" = --version ]; then echo 'QEMU emulator version {version} (fake)'; exit 0; fi\necho '{complaint}' >&2\nexit 1\n"
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    dir
}

fn run_seed_with(qemu_dir: &Path) -> (i32, String) {
    let spec = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml");
    let out = tempfile::tempdir().unwrap();
    let path = format!("{}:/usr/bin:/bin", qemu_dir.display());
    let (code, err) = rig(
        &[
            "run".as_ref(),
            spec.as_os_str(),
            "--out".as_ref(),
            out.path().as_os_str(),
        ],
        Some(&path),
    );
    let last = err.lines().last().unwrap_or_default().to_string();
    (code, last)
}

#[test]
fn a_qemu_too_old_for_the_plugin_says_what_to_install() {
    let fake = fake_qemu("7.2.15", "unused");
    let (code, err) = run_seed_with(fake.path());
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with("rig: error: "), "{err}");
    assert!(err.contains("7.2 is too old"), "{err}");
    assert!(err.contains("bookworm-backports"), "{err}");
}

#[test]
fn a_qemu_without_plugin_support_says_what_to_install() {
    let fake = fake_qemu(
        "10.0.2",
        "qemu-system-arm: -plugin x.so: plugin interface not enabled in this build",
    );
    let (code, err) = run_seed_with(fake.path());
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("cannot load the rig's lockstep plugin"),
        "{err}"
    );
    assert!(err.contains("plugin interface not enabled"), "{err}");
    assert!(err.contains(">= 9.2"), "{err}");
}
