//! The serial bus node: a board behind a "USB-RS485 adapter" (one end of a pty) in a hub on host
//! time. The board is the real MF state machine (`board_logic::mf::MfBoard`) on the pty's other
//! end; the IA's polls come from a scripted node. The trace decodes to poll, answer, poll, ...
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use board_logic::mf::{MfBoard, MfConfig};
use bus_hub::{FakeNode, Hub, HubConfig, NodeEventKind, RecordingSink};
use bus_protocol::instructions::Poll;
use bus_protocol::{Address, Frame};
use rig_bench::serial::{self, SerialSettings};
use rig_bench::serial_node::SerialNode;
use serialport::{SerialPort, TTYPort};

fn poll_bytes(to: u8) -> Vec<u8> {
    let mut buf = [0u8; bus_protocol::MAX_FRAME];
    let n = Frame::new(Address::IA, Address::new(to).unwrap(), Poll { budget: 8 })
        .encode(&mut buf)
        .unwrap();
    buf[..n].to_vec()
}

/// MF board 1 on the pty's `end` until `stop`.
fn board(mut end: TTYPort, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        end.set_timeout(Duration::from_millis(1)).unwrap();
        let t0 = Instant::now();
        let mut mf = MfBoard::new(Address::new(1).unwrap(), MfConfig::DEFAULT);
        let mut buf = [0u8; 64];
        while !stop.load(Ordering::Relaxed) {
            // A timeout reads nothing.
            let n: usize = end.read(&mut buf).unwrap_or_default();
            for &b in &buf[..n] {
                let out = mf.on_bus_byte(b, t0.elapsed().as_micros() as u64);
                if let Some(answer) = out.answer {
                    let _ = end.write_all(&answer);
                }
            }
        }
    })
}

#[test]
fn a_board_behind_a_serial_port_answers_the_polls_in_a_host_time_hub() {
    let (end, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    let opened = serial::open(&SerialSettings::new(&path, 1_000_000)).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let board = board(end, stop.clone());

    let mut hub = Hub::new(HubConfig::new(1_000_000)).unwrap();
    let mut ia = FakeNode::new("ia");
    for k in 0..5u64 {
        ia = ia.send_at(5_000_000 + k * 10_000_000, &poll_bytes(1));
    }
    hub.add_node(Box::new(ia));
    hub.add_node(Box::new(
        SerialNode::new("mf1", opened.port, false).unwrap(),
    ));
    let mut sink = RecordingSink::default();
    hub.run_until(&AtomicBool::new(false), Some(60_000_000), &mut sink)
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    board.join().unwrap();

    let names = ["ia".to_string(), "mf1".to_string()];
    let trace = rig_scenario::trace::decode(&sink.wire, &names, 10_000);
    let frames: Vec<String> = trace
        .frames
        .iter()
        .map(|f| format!("{} {}", f.node, f.text))
        .collect();
    assert_eq!(frames.len(), 10, "{frames:#?}");
    for pair in frames.chunks(2) {
        assert!(pair[0].starts_with("ia Poll"), "{pair:?}");
        assert!(pair[1].starts_with("mf1 NothingToSend"), "{pair:?}");
    }
    assert!(trace.frames.iter().all(|f| !f.error));
    assert!(
        !sink
            .node_events
            .iter()
            .any(|e| matches!(e.kind, NodeEventKind::Disconnected { .. })),
        "{:?}",
        sink.node_events
    );
}

/// The far end answers each poll with a `NothingToSend` handed over in two pieces, `pause`
/// apart (as an adapter's USB packets or QEMU's writes may hand a frame over).
fn split_answerer(
    mut end: TTYPort,
    pause: Duration,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        end.set_timeout(Duration::from_millis(1)).unwrap();
        let mut answer = [0u8; bus_protocol::MAX_FRAME];
        let n = Frame::new(
            Address::new(1).unwrap(),
            Address::IA,
            bus_protocol::instructions::NothingToSend {},
        )
        .encode(&mut answer)
        .unwrap();
        let mut seen = 0;
        let mut buf = [0u8; 64];
        while !stop.load(Ordering::Relaxed) {
            seen += end.read(&mut buf).unwrap_or_default();
            // A poll is 9 bytes.
            if seen >= 9 {
                seen -= 9;
                end.write_all(&answer[..4]).unwrap();
                std::thread::sleep(pause);
                end.write_all(&answer[4..n]).unwrap();
            }
        }
    })
}

/// Runs 3 polls against a split answerer through a node made by `node`; the decoded frames.
fn split_run(node: impl FnOnce(TTYPort) -> SerialNode) -> Vec<rig_scenario::trace::TraceFrame> {
    let (end, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    let opened = serial::open(&SerialSettings::new(&path, 1_000_000)).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let far = split_answerer(end, Duration::from_millis(3), stop.clone());
    let mut hub = Hub::new(HubConfig::new(1_000_000)).unwrap();
    let mut ia = FakeNode::new("ia");
    for k in 0..3u64 {
        ia = ia.send_at(5_000_000 + k * 30_000_000, &poll_bytes(1));
    }
    hub.add_node(Box::new(ia));
    hub.add_node(Box::new(node(opened.port)));
    let mut sink = RecordingSink::default();
    hub.run_until(&AtomicBool::new(false), Some(100_000_000), &mut sink)
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    far.join().unwrap();
    let names = ["ia".to_string(), "mf1".to_string()];
    rig_scenario::trace::decode(&sink.wire, &names, 10_000).frames
}

#[test]
fn a_frame_handed_over_in_pieces_is_put_on_the_wire_whole() {
    let answers = |frames: &[rig_scenario::trace::TraceFrame]| -> Vec<String> {
        frames
            .iter()
            .filter(|f| f.node == "mf1")
            .map(|f| f.text.clone())
            .collect()
    };
    // As read: each answer falls apart at the pause (the receivers' idle timeout is 4 chars).
    let raw = split_run(|p| SerialNode::new("mf1", p, false).unwrap());
    assert!(raw.iter().any(|f| f.node == "mf1" && f.error), "{raw:#?}");
    // Joined across gaps shorter than 20 ms: whole.
    let joined = split_run(|p| {
        SerialNode::new("mf1", p, false)
            .unwrap()
            .with_reassembly(20_000_000)
    });
    assert_eq!(answers(&joined), ["NothingToSend"; 3], "{joined:#?}");
    // With the bus's framing the frame goes out as soon as it is complete, long before the
    // 20 ms gap would have run out.
    let framed = split_run(|p| {
        SerialNode::new("mf1", p, false)
            .unwrap()
            .with_reassembly(20_000_000)
            .with_bus_frames()
    });
    assert_eq!(answers(&framed), ["NothingToSend"; 3], "{framed:#?}");
    for (polls, answer) in framed
        .iter()
        .filter(|f| f.node == "ia")
        .zip(framed.iter().filter(|f| f.node == "mf1"))
    {
        let after_ms = (answer.start_ns as f64 - polls.end_ns as f64) / 1e6;
        assert!(
            after_ms < 15.0,
            "answer {after_ms} ms after its poll: held for the gap"
        );
    }
}
