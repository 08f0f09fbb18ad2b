//! Writes dynamixel's fuzz seed corpora (`fuzz/corpus/decode_instruction/`,
//! `fuzz/corpus/decode_status/`) from the encoders; `tests/corpus.rs` checks them. Run by
//! `just corpus` (`cargo run -p dynamixel --example write_dynamixel_corpus`).

#[path = "../tests/corpus/seeds.rs"]
mod seeds;

fn main() {
    let dir = seeds::fuzz_dir();
    for (target, seeds) in seeds::corpus() {
        let (n, written) = dir.write_seeds(target, seeds);
        println!(
            "{}: {n} seeds, {written} written",
            dir.path().join("corpus").join(target).display()
        );
    }
}
