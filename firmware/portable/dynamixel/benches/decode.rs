//! Decode throughput over a mix of valid packets and garbage (the stream and the loop are the
//! shared ones of `stream_core::testkit`).
//! Run: `cargo bench -p dynamixel --bench decode -- --quick`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use stream_core::testkit::{mixed_stream, Mix};

use dynamixel::*;

const MIX: Mix = Mix {
    frames: 4000,
    seed: 0x9E37_79B9,
    garbage: |i| i % 5,
    sync_like: None,
};

fn streams() -> (Vec<u8>, Vec<u8>) {
    let mut buf = [0u8; MAX_PACKET];
    let instr: Vec<Vec<u8>> = [
        InstructionPacket::ping(7),
        InstructionPacket::read(7, addr::PRESENT_POSITION, 2),
        InstructionPacket::write(7, addr::GOAL_POSITION, &[0, 2, 226, 0]).unwrap(),
        InstructionPacket::sync_write(30, 4, &[(6, &[0, 2, 10, 0]), (7, &[255, 3, 20, 0])])
            .unwrap(),
    ]
    .iter()
    .map(|p| {
        let n = p.encode(&mut buf).unwrap();
        buf[..n].to_vec()
    })
    .collect();
    let status: Vec<Vec<u8>> = [
        StatusPacket::new(7, ErrorFlags::NONE),
        StatusPacket::with_params(7, ErrorFlags::NONE, &[0, 2]).unwrap(),
    ]
    .iter()
    .map(|p| {
        let n = p.encode(&mut buf).unwrap();
        buf[..n].to_vec()
    })
    .collect();
    (mixed_stream(&instr, MIX), mixed_stream(&status, MIX))
}

fn bench(c: &mut Criterion) {
    let (instr, status) = streams();
    let mut g = c.benchmark_group("dynamixel");
    g.throughput(Throughput::Bytes(instr.len() as u64));
    stream_core::bench_push!(g, "instruction_decoder", &instr, InstructionDecoder::new());
    stream_core::bench_push!(g, "raw_decoder_instructions", &instr, PacketDecoder::new());
    g.throughput(Throughput::Bytes(status.len() as u64));
    stream_core::bench_push!(g, "status_decoder", &status, StatusDecoder::new());
    stream_core::bench_push!(g, "raw_decoder_status", &status, PacketDecoder::new());
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
