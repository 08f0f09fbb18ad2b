//! Decode throughput over a mix of valid frames and garbage (the stream and the loop are the
//! shared ones of `stream_core::testkit`).
//! Run: `cargo bench -p bus-protocol --bench decode -- --quick`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use stream_core::testkit::{mixed_stream, Mix};

use bus_protocol::*;

fn stream() -> Vec<u8> {
    let mf1 = Address::multi_function(1).unwrap();
    let frames = [
        Frame::new(
            Address::IA,
            Address::BROADCAST,
            MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]).unwrap(),
        ),
        Frame::new(Address::IA, mf1, Poll { budget: 4 }),
        Frame::new(
            mf1,
            Address::IA,
            PoseReport {
                x_mm: 1200,
                y_mm: 800,
                theta_mrad: -1571,
            },
        ),
        Frame::new(
            mf1,
            Address::IA,
            InputsReport {
                contacts: 3,
                digital: 1,
                analog: [100, 200, 300, 4000],
            },
        ),
        Frame::new(
            Address::IA,
            mf1,
            Goto {
                x_mm: 1500,
                y_mm: 1000,
            },
        ),
    ];
    let frames: Vec<Vec<u8>> = frames
        .iter()
        .map(|f| f.to_bytes().unwrap().to_vec())
        .collect();
    // ~25% garbage, including sync-like bytes.
    mixed_stream(
        &frames,
        Mix {
            frames: 2000,
            seed: 0x1234_5678,
            garbage: |i| (i % 7) * 2,
            sync_like: Some(0xA5),
        },
    )
}

fn bench(c: &mut Criterion) {
    let data = stream();
    let mut g = c.benchmark_group("bus-protocol");
    g.throughput(Throughput::Bytes(data.len() as u64));
    stream_core::bench_push!(g, "typed_decoder_push", &data, Decoder::new());
    stream_core::bench_push!(g, "raw_decoder_push", &data, FrameDecoder::new());
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
