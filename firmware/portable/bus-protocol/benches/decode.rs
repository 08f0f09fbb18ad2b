//! Decode throughput over a mix of valid frames and garbage.
//! Run: `cargo bench -p bus-protocol --bench decode -- --quick`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};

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
    let mut out = Vec::new();
    let mut seed = 0x1234_5678u32;
    for i in 0..2000 {
        out.extend_from_slice(&frames[i % frames.len()].to_bytes().unwrap());
        // ~25% garbage, including sync-like bytes.
        for _ in 0..(i % 7) * 2 {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let b = (seed >> 16) as u8;
            out.push(if b < 16 { 0xA5 } else { b });
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let data = stream();
    let mut g = c.benchmark_group("bus-protocol");
    g.throughput(Throughput::Bytes(data.len() as u64));
    g.bench_function("typed_decoder_push", |b| {
        b.iter(|| {
            let mut d = Decoder::new();
            let mut ok = 0usize;
            for &byte in black_box(&data[..]) {
                if let Some(Ok(_)) = d.push(byte) {
                    ok += 1;
                }
                while let Some(r) = d.poll() {
                    ok += r.is_ok() as usize;
                }
            }
            black_box(ok)
        })
    });
    g.bench_function("raw_decoder_push", |b| {
        b.iter(|| {
            let mut d = FrameDecoder::new();
            let mut ok = 0usize;
            for &byte in black_box(&data[..]) {
                if let Some(Ok(_)) = d.push(byte) {
                    ok += 1;
                }
                while let Some(r) = d.poll() {
                    ok += r.is_ok() as usize;
                }
            }
            black_box(ok)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
