//! Selects the chip's linker fragments: `memory.x` (flash/RAM layout) and, for the LPC chips
//! whose device tables live in this crate, `device.x` (interrupt handler defaults).
//! The lm3s6965 device crate ships its own `memory.x` and `device.x`.
use std::{env, fs, path::PathBuf};

fn main() {
    let chips: Vec<&str> = ["qemu", "lpc1769", "lpc1347"]
        .into_iter()
        .filter(|c| env::var_os(format!("CARGO_FEATURE_{}", c.to_uppercase())).is_some())
        .collect();
    match chips.as_slice() {
        [_] => {}
        [] => panic!("bsp: enable one chip feature: qemu, lpc1769 or lpc1347"),
        many => panic!("bsp: chip features {many:?} are exclusive; enable exactly one"),
    }
    let chip = chips[0];
    println!("cargo:rerun-if-changed=build.rs");
    if chip == "qemu" {
        return; // lm3s6965 provides memory.x and device.x
    }
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    for (name, src) in [("memory.x", "memory"), ("device.x", "device")] {
        let from = format!("link/{chip}-{src}.x");
        println!("cargo:rerun-if-changed={from}");
        fs::copy(&from, out.join(name)).unwrap_or_else(|e| panic!("bsp: copy {from}: {e}"));
    }
    println!("cargo:rustc-link-search={}", out.display());
}
