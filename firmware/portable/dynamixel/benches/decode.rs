//! Decode throughput over a mix of valid packets and garbage.
//! Run: `cargo bench -p dynamixel --bench decode -- --quick`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};

use dynamixel::*;

fn stream() -> (Vec<u8>, Vec<u8>) {
    let mut buf = [0u8; MAX_PACKET];
    let instr = [
        InstructionPacket::ping(7),
        InstructionPacket::read(7, addr::PRESENT_POSITION, 2),
        InstructionPacket::write(7, addr::GOAL_POSITION, &[0, 2, 226, 0]).unwrap(),
        InstructionPacket::sync_write(30, 4, &[(6, &[0, 2, 10, 0]), (7, &[255, 3, 20, 0])])
            .unwrap(),
    ];
    let status = [
        StatusPacket::new(7, ErrorFlags::NONE),
        StatusPacket::with_params(7, ErrorFlags::NONE, &[0, 2]).unwrap(),
    ];
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut seed = 0x9E37_79B9u32;
    for i in 0..4000 {
        let n = instr[i % instr.len()].encode(&mut buf).unwrap();
        a.extend_from_slice(&buf[..n]);
        let n = status[i % status.len()].encode(&mut buf).unwrap();
        b.extend_from_slice(&buf[..n]);
        for _ in 0..(i % 5) {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let x = (seed >> 16) as u8;
            a.push(x);
            b.push(x);
        }
    }
    (a, b)
}

fn bench(c: &mut Criterion) {
    let (instr, status) = stream();
    let mut g = c.benchmark_group("dynamixel");
    g.throughput(Throughput::Bytes(instr.len() as u64));
    g.bench_function("instruction_decoder", |bch| {
        bch.iter(|| {
            let mut d = InstructionDecoder::new();
            let mut ok = 0usize;
            for &x in black_box(&instr[..]) {
                if let Some(r) = d.push(x) {
                    ok += r.is_ok() as usize;
                    while let Some(r) = d.poll() {
                        ok += r.is_ok() as usize;
                    }
                }
            }
            black_box(ok)
        })
    });
    g.throughput(Throughput::Bytes(status.len() as u64));
    g.bench_function("status_decoder", |bch| {
        bch.iter(|| {
            let mut d = StatusDecoder::new();
            let mut ok = 0usize;
            for &x in black_box(&status[..]) {
                if let Some(r) = d.push(x) {
                    ok += r.is_ok() as usize;
                    while let Some(r) = d.poll() {
                        ok += r.is_ok() as usize;
                    }
                }
            }
            black_box(ok)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
