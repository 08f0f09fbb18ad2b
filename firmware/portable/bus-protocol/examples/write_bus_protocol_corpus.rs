//! Writes bus-protocol's fuzz seed corpus (`fuzz/corpus/decode/`) from the encoder;
//! `tests/corpus.rs` checks it. Run by `just corpus`
//! (`cargo run -p bus-protocol --example write_bus_protocol_corpus`).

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
