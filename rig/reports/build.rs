//! Finds the external tools some tests check our outputs with (`tests/support/tools.rs`): where
//! one is missing and `CI` is not set, sets the cfg `missing_<tool>` so that its tests are
//! `#[ignore]`d, with the reason shown in the test listing. Under CI nothing is ignored: a test
//! whose tool is missing fails, naming it (CI installs them through `scripts/setup`).
//!
//! Reruns when `PATH` or `CI` changes; after installing a tool on an unchanged `PATH`, touch
//! this file (or `cargo clean -p rig-reports`) to run its tests.

#[path = "tests/support/tools.rs"]
#[allow(dead_code)]
mod tools;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=tests/support/tools.rs");
    println!("cargo:rerun-if-env-changed=PATH");
    println!("cargo:rerun-if-env-changed=CI");
    let ci = std::env::var_os("CI").is_some_and(|v| !v.is_empty());
    for tool in &tools::TOOLS {
        println!("cargo::rustc-check-cfg=cfg({})", tool.cfg);
        if tool.find().is_none() {
            if ci {
                println!("cargo::warning={} (CI: its tests will fail)", tool.missing);
            } else {
                println!("cargo:rustc-cfg={}", tool.cfg);
            }
        }
    }
}
