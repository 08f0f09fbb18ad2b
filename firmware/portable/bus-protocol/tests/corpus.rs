//! The fuzz seed corpus (generated from the encoder: `seeds.rs`, written by `just corpus`),
//! checked against the committed files, and replayed (with `fuzz/regressions/`) through the
//! decoder by a normal test so CI needs no nightly toolchain.

#[path = "corpus/seeds.rs"]
mod seeds;

use bus_protocol::*;
use seeds::{corpus, enc, fuzz_dir, seeds, TARGET};

/// The committed seeds are what the generator makes today (else: `just corpus`).
#[test]
fn committed_seeds_are_current() {
    let dir = fuzz_dir();
    for (target, seeds) in corpus() {
        dir.assert_seeds_current(target, seeds);
    }
}

/// What the fuzz target does: decode everything, check invariants.
fn check(bytes: &[u8]) {
    let mut d = Decoder::new();
    let mut events: Vec<_> = d.events(bytes).collect();
    while let Some(e) = d.idle() {
        events.push(e);
        while let Some(e) = d.poll() {
            events.push(e);
        }
    }
    for f in events.into_iter().flatten() {
        let re = enc(&f);
        assert!(
            bytes.windows(re.len()).any(|w| w == &re[..]),
            "re-encoded frame not in input"
        );
    }
}

#[test]
fn replay_fuzz_corpus_and_regressions() {
    fuzz_dir().replay(&[TARGET], |_, bytes| check(bytes));
}

#[test]
fn seeds_decode_as_expected() {
    for (name, bytes) in seeds() {
        check(&bytes);
        if name == "three_frames" {
            let ok = Decoder::new().events(&bytes).filter(|e| e.is_ok()).count();
            assert_eq!(ok, 3);
        }
    }
}
