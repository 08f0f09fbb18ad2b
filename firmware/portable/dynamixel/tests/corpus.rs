//! The fuzz seed corpora (generated from the encoders: `seeds.rs`, written by `just corpus`),
//! checked against the committed files, and replayed (with `fuzz/regressions/`) as a
//! regression test.

#[path = "corpus/seeds.rs"]
mod seeds;

use dynamixel::*;
use seeds::{corpus, enc_i, enc_s, fuzz_dir, instruction_seeds, status_seeds};

/// The committed seeds are what the generators make today (else: `just corpus`).
#[test]
fn committed_seeds_are_current() {
    let dir = fuzz_dir();
    for (target, seeds) in corpus() {
        dir.assert_seeds_current(target, seeds);
    }
}

fn check(bytes: &[u8]) {
    InstructionDecoder::new().feed_all(bytes, |e| {
        if let Ok(p) = e {
            let re = enc_i(&p);
            assert!(bytes.windows(re.len()).any(|w| w == &re[..]));
        }
    });
    StatusDecoder::new().feed_all(bytes, |e| {
        if let Ok(p) = e {
            let re = enc_s(&p);
            assert!(bytes.windows(re.len()).any(|w| w == &re[..]));
        }
    });
}

#[test]
fn replay_fuzz_corpus_and_regressions() {
    fuzz_dir().replay(&["decode_instruction", "decode_status"], |_, bytes| {
        check(bytes)
    });
}

#[test]
fn seeds_decode() {
    for (name, b) in instruction_seeds() {
        check(&b);
        let mut ok = 0;
        InstructionDecoder::new().feed_all(&b, |e| ok += e.is_ok() as usize);
        assert!(ok >= 1, "{name}");
    }
    for (_, b) in status_seeds() {
        check(&b);
    }
}
