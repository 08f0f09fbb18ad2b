# Tasks of the robot firmware + HIL rig. `just` lists them. Every task assumes
# `scripts/setup` has run (the README's quick start does it).
set shell := ["bash", "-euo", "pipefail", "-c"]

# Where the real-chip images go, apart from the QEMU ones the rig boots.
lpc_target := justfile_directory() / "firmware/target/lpc"

default:
    @just --list

# Install what is missing (QEMU, lld, the cross toolchain, just, nextest).
setup:
    scripts/setup

# Build the three board images for QEMU (lm3s6965evb).
firmware:
    scripts/fw-cargo build --release

# Test-only images: an MF that holds its answers back (feature `test-answer-delay`), for the
# suite that checks the rig, not the firmware, measures latency.
firmware-test:
    CARGO_TARGET_DIR={{justfile_directory()}}/firmware/target/test-delay scripts/fw-cargo build --release -p mf --features test-answer-delay

# Where the flash algorithms go, and where they run: linked at the address probe-rs loads them
# (bottom of the SRAM at 0x1000_0000 on both chips, above the ISP handler's RAM; the IAP ROM
# keeps the top 32 bytes).
algo_target := justfile_directory() / "firmware/target/flash-algo"
algo_load := "0x10000400"

# Build the probe-rs flash algorithms (LPC17xx, LPC13xx; IAP ROM) for rig/probe/targets/.
# `rig probe gen-target` turns them into the YAML; `just bless` regenerates the checked-in one.
flash-algos:
    RUSTFLAGS="-C link-arg=--nmagic -C link-arg=-Tmemory.x -C link-arg=--defsym=ALGO_PLACEMENT_START_ADDRESS={{algo_load}}" CARGO_TARGET_DIR={{algo_target}} scripts/fw-cargo build --release --manifest-path flash-algo/Cargo.toml

# The rig's QEMU lockstep plugin (loaded by every scenario run).
plugin:
    cargo build --quiet -p qemu-lockstep

# Build the real-chip images: IA and MF for the LPC1769, power for the LPC1347.
firmware-lpc:
    CARGO_TARGET_DIR={{lpc_target}} scripts/fw-cargo build --release -p ia -p mf --no-default-features --features ia/lpc1769,mf/lpc1769
    CARGO_TARGET_DIR={{lpc_target}} scripts/fw-cargo build --release -p power --no-default-features --features power/lpc1347

# Put `rig` on the PATH (~/.cargo/bin): `rig run SPEC`, `rig tap`, ... from any directory.
install:
    cargo install --locked --path rig/cli

# The seed scenario end to end (two MF boards in QEMU, emulated IA and servos), summarised.
demo: firmware plugin
    cargo run --quiet -p rig -- demo

# The seed scenario on the bench without hardware: both MF images in QEMU behind pseudo-terminals,
# opened as USB adapters, on the host clock (specs/bench/rehearsal.toml).
bench-rehearsal: firmware plugin
    cargo run --quiet -p rig -- run specs/servo-move-seed.toml --bench specs/bench/rehearsal.toml --out runs/bench-rehearsal

# The motion demo: one MF board drives the chassis model around a 1 m square
# (specs/goto-square.toml); prints where trajectory.svg is.
demo-motion: firmware plugin
    cargo run --quiet -p rig -- demo --spec specs/goto-square.toml --out runs/demo-motion

# The whole robot plays a match: the IA, MF 1 and power images in QEMU, a scripted opponent,
# the referee (specs/match-qemu.toml). The full 90 s match takes about 3 minutes (0.47x
# real time here, the boards sleeping in wfi); `just demo-match 20000` plays its first 20 s.
# Prints where report.html (the match replay) is.
demo-match duration_ms="93000": firmware plugin
    cargo run --quiet -p rig -- run specs/match-qemu.toml --duration-ms {{duration_ms}} --out runs/demo-match

# The match benchmark: a full 90 s match on native boards, then with the images in QEMU (the
# figures of the issue's note: score, actions, real-time factor, the IA's ticks).
bench-match: firmware plugin
    cargo build --release --quiet -p rig
    target/release/rig run specs/match-native.toml --out runs/bench-match-native
    target/release/rig run specs/match-qemu.toml --out runs/bench-match-qemu

# Boot one board in QEMU: `just qemu mf --address 3`.
qemu board *args: firmware plugin
    cargo run --quiet -p rig -- qemu firmware/target/thumbv7m-none-eabi/release/{{board}} {{args}}

# The whole test suite: host tests of every crate, firmware builds for every chip, QEMU boots.
test: firmware firmware-lpc firmware-test flash-algos plugin
    cargo test --workspace --doc --quiet
    cargo nextest run --workspace --no-fail-fast

# Flash and RAM of each board image, against the budgets.
sizes: firmware firmware-lpc
    cargo run --quiet -p rig -- size firmware/target/thumbv7m-none-eabi/release/{ia,mf,power}
    cargo run --quiet -p rig -- size {{lpc_target}}/thumbv7m-none-eabi/release/{ia,mf,power}
    @# The wire codecs' flash: codec-full minus codec-base (firmware/codec-size), budget 6 KB.
    cargo run --quiet -p rig -- size firmware/target/thumbv7m-none-eabi/release/codec-{base,full} | awk '{ print } $1 ~ /codec-base$/ { b = $2 } $1 ~ /codec-full$/ { f = $2 } END { d = f - b; printf "codec flash (codec-full - codec-base): %d bytes, budget 6144: %s\n", d, (d <= 6144 ? "ok" : "OVER BUDGET"); exit (d > 6144) }'

# Cortex-M3 figures under QEMU's instruction counter: A* and strategy (astar-bench), one motion
# control step (motion-bench). Each prints instructions, guest µs and a real-chip lower bound.
bench-m3:
    scripts/fw-cargo build --release -p astar-bench -p motion-bench
    for b in astar-bench motion-bench; do qemu-system-arm -machine lm3s6965evb -cpu cortex-m3 -nographic -icount shift=3,align=off,sleep=off -semihosting-config enable=on,target=native -kernel firmware/target/thumbv7m-none-eabi/release/$b; done

# The crates' `committed_seeds_are_current` tests check what it writes.
# Regenerate the fuzz seed corpora (fuzz/corpus/ of bus-protocol and dynamixel) from the encoders.
corpus:
    cargo run --quiet -p bus-protocol --example write_bus_protocol_corpus
    cargo run --quiet -p dynamixel --example write_dynamixel_corpus

# bus-protocol's test `spec_is_current` checks what it writes.
# Regenerate specs/protocol.md from bus-protocol's instruction table and template.
specs:
    cargo run --quiet -p bus-protocol --features std --example write_protocol_spec

# run-format's test `checked_in_schemas_are_current` checks what it writes.
# Regenerate the run directory's JSON Schemas (specs/run-format/) from rig/run-format's types.
schemas:
    cargo run --quiet -p run-format --bin run-format-schemas

# The corpora, specs/protocol.md and the run-format schemas first (`just corpus`, `just specs`,
# `just schemas`), then the suite runs with INSTA_UPDATE=always (insta snapshots) and
# UPDATE_SPECS=1 (rig/probe's target YAML).
# Regenerate every golden file, then review with `git diff`.
bless: flash-algos corpus specs schemas
    INSTA_UPDATE=always UPDATE_SPECS=1 cargo nextest run --workspace --no-fail-fast

# Format and lint both workspaces.
lint:
    cargo fmt --all --check
    cargo clippy --workspace --all-targets -- -D warnings
    cd firmware && cargo fmt --all --check
    scripts/fw-cargo clippy --release -- -D warnings
    cd firmware/flash-algo && cargo fmt --all --check
    CARGO_TARGET_DIR={{algo_target}} scripts/fw-cargo clippy --release --manifest-path flash-algo/Cargo.toml -- -D warnings
