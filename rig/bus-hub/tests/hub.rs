//! Deterministic tests of the medium (manual clock, fake nodes) and real-socket tests.

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus_hub::{
    FakeNode, Hub, HubConfig, ManualClock, NodeEventKind, NodeId, NodeOptions, RecordingSink,
    Responder, ResponderNode, RunEnd, RxChar, UnixSocketNode, WireFlags,
};

fn manual_hub(baud: u32) -> (Hub, ManualClock) {
    let clock = ManualClock::new();
    let hub = Hub::with_clock(HubConfig::new(baud), Box::new(clock.clone())).expect("hub");
    (hub, clock)
}

/// Steps the hub at every `step_ns` until `until_ns` inclusive.
fn run_steps(
    hub: &mut Hub,
    clock: &ManualClock,
    until_ns: u64,
    step_ns: u64,
    sink: &mut RecordingSink,
) {
    loop {
        hub.step(sink);
        if clock.now_ns_pub() >= until_ns {
            break;
        }
        clock.advance_ns(step_ns);
    }
}

trait NowPub {
    fn now_ns_pub(&self) -> u64;
}
impl NowPub for ManualClock {
    fn now_ns_pub(&self) -> u64 {
        bus_hub::Clock::now_ns(self)
    }
}

#[test]
fn delivers_to_all_others_not_to_sender() {
    let (mut hub, clock) = manual_hub(1_000_000);
    let a = FakeNode::new("a").send_at(0, &[1, 2, 3]);
    let b = FakeNode::new("b");
    let c = FakeNode::new("c");
    let (pa, pb, pc) = (a.handle(), b.handle(), c.handle());
    let ida = hub.add_node(Box::new(a));
    hub.add_node(Box::new(b));
    hub.add_node(Box::new(c));
    assert_eq!(ida, NodeId(0));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 100_000, 1_000, &mut sink);
    assert_eq!(pb.received_bytes(), vec![1, 2, 3]);
    assert_eq!(pc.received_bytes(), vec![1, 2, 3]);
    assert!(pa.received().is_empty(), "no echo to the sender by default");
    assert_eq!(sink.wire.len(), 3);
    assert!(sink
        .wire
        .iter()
        .all(|e| e.node == ida && e.flags == WireFlags::NONE));
    let st = hub.stats();
    assert_eq!(st.nodes[0].tx_chars, 3);
    assert_eq!(st.nodes[1].rx_chars, 3);
    assert_eq!(st.nodes[0].rx_chars, 0);
    assert_eq!(st.wire_chars, 3);
    assert_eq!(st.collisions, 0);
    assert_eq!(hub.node_names(), vec!["a", "b", "c"]);
}

#[test]
fn local_echo_is_per_node() {
    let (mut hub, clock) = manual_hub(1_000_000);
    let a = FakeNode::new("a").send_at(0, &[7]);
    let b = FakeNode::new("b").send_at(50_000, &[8]);
    let (pa, pb) = (a.handle(), b.handle());
    hub.add_node_with(Box::new(a), NodeOptions { local_echo: true });
    hub.add_node(Box::new(b));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 100_000, 1_000, &mut sink);
    assert_eq!(pa.received_bytes(), vec![7, 8], "a hears itself and b");
    assert_eq!(pb.received_bytes(), vec![7], "b does not hear itself");
}

#[test]
fn wire_times_at_1_mbaud() {
    let (mut hub, clock) = manual_hub(1_000_000);
    hub.add_node(Box::new(FakeNode::new("a").send_at(0, &[1, 2, 3])));
    hub.add_node(Box::new(FakeNode::new("b")));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 50_000, 500, &mut sink);
    let t: Vec<(u64, u64)> = sink.wire.iter().map(|e| (e.start_ns, e.end_ns)).collect();
    assert_eq!(t, vec![(0, 10_000), (10_000, 20_000), (20_000, 30_000)]);
    assert_eq!(sink.wire[2].end_us(), 30);
}

#[test]
fn wire_times_at_115200_do_not_drift() {
    let (mut hub, clock) = manual_hub(115_200);
    let burst = [0u8; 100];
    hub.add_node(Box::new(FakeNode::new("a").send_at(1_000, &burst)));
    hub.add_node(Box::new(FakeNode::new("b")));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 10_000_000, 1_000, &mut sink);
    assert_eq!(sink.wire.len(), 100);
    // 10 bits / 115200 = 86 805.55 ns per character.
    assert_eq!(sink.wire[0].start_ns, 1_000);
    assert_eq!(sink.wire[0].end_ns, 1_000 + 86_805);
    assert_eq!(sink.wire[1].end_ns, 1_000 + 173_611);
    // 100 characters: exactly 1000 bits = 8 680 555 ns, no accumulated rounding.
    assert_eq!(sink.wire[99].end_ns, 1_000 + 8_680_555);
    for w in sink.wire.windows(2) {
        assert_eq!(w[0].end_ns, w[1].start_ns, "back to back");
    }
}

#[test]
fn receivers_get_a_byte_no_earlier_than_its_wire_end() {
    let (mut hub, clock) = manual_hub(1_000_000);
    hub.add_node(Box::new(FakeNode::new("a").send_at(0, &[0xAA, 0xBB])));
    let b = FakeNode::new("b");
    let pb = b.handle();
    hub.add_node(Box::new(b));
    let mut sink = RecordingSink::default();
    let r = hub.step(&mut sink);
    assert_eq!(r.scheduled, 2);
    assert_eq!(r.next_deadline_ns, Some(10_000));
    clock.set_ns(9_999);
    hub.step(&mut sink);
    assert!(pb.received().is_empty(), "still on the wire at 9.999 µs");
    clock.set_ns(10_000);
    hub.step(&mut sink);
    assert_eq!(pb.received_bytes(), vec![0xAA]);
    clock.set_ns(19_999);
    hub.step(&mut sink);
    assert_eq!(pb.received_bytes(), vec![0xAA]);
    clock.set_ns(25_000);
    hub.step(&mut sink);
    let rx = pb.received();
    assert_eq!(rx.len(), 2);
    assert_eq!(rx[1].rx.end_ns, 20_000);
    assert_eq!(rx[1].at_ns, 25_000);
    assert!(rx.iter().all(|r| r.at_ns >= r.rx.end_ns));
}

#[test]
fn a_nodes_bytes_are_serialised() {
    let (mut hub, clock) = manual_hub(1_000_000);
    // Second byte arrives while the first is on the wire: it waits. Third arrives after idle.
    hub.add_node(Box::new(
        FakeNode::new("a")
            .send_at(0, &[1])
            .send_at(3_000, &[2])
            .send_at(40_000, &[3]),
    ));
    hub.add_node(Box::new(FakeNode::new("b")));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 60_000, 1_000, &mut sink);
    let t: Vec<(u64, u64)> = sink.wire.iter().map(|e| (e.start_ns, e.end_ns)).collect();
    assert_eq!(t, vec![(0, 10_000), (10_000, 20_000), (40_000, 50_000)]);
}

#[test]
fn collision_corrupts_both_and_is_counted() {
    let (mut hub, clock) = manual_hub(1_000_000);
    hub.add_node(Box::new(FakeNode::new("a").send_at(0, &[0xF0])));
    hub.add_node(Box::new(FakeNode::new("b").send_at(5_000, &[0x3C])));
    let c = FakeNode::new("c");
    let pc = c.handle();
    hub.add_node(Box::new(c));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 40_000, 1_000, &mut sink);
    assert_eq!(sink.wire.len(), 2);
    for e in &sink.wire {
        assert!(e.flags.collided(), "{e:?}");
        assert_eq!(e.line, 0xF0 & 0x3C);
    }
    assert_eq!((sink.wire[0].node, sink.wire[0].byte), (NodeId(0), 0xF0));
    assert_eq!((sink.wire[1].node, sink.wire[1].byte), (NodeId(1), 0x3C));
    assert_eq!(pc.received_bytes(), vec![0x30, 0x30]);
    assert!(pc.received().iter().all(|r| r.rx.flags.collided()));
    let st = hub.stats();
    assert_eq!(st.collisions, 1);
    assert_eq!(st.nodes[0].collided_chars, 1);
    assert_eq!(st.nodes[1].collided_chars, 1);
    assert_eq!(st.nodes[2].collided_chars, 0);
}

#[test]
fn a_full_duplex_link_carries_both_directions_at_once() {
    let clock = ManualClock::new();
    let mut hub =
        Hub::with_clock(HubConfig::full_duplex(1_000_000), Box::new(clock.clone())).unwrap();
    let a = FakeNode::new("a").send_at(0, &[0xF0]);
    let b = FakeNode::new("b").send_at(5_000, &[0x3C]);
    let (pa, pb) = (a.handle(), b.handle());
    hub.add_node(Box::new(a));
    hub.add_node(Box::new(b));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 40_000, 1_000, &mut sink);
    assert!(
        sink.wire.iter().all(|e| !e.flags.collided()),
        "{:?}",
        sink.wire
    );
    assert_eq!(pb.received_bytes(), vec![0xF0]);
    assert_eq!(pa.received_bytes(), vec![0x3C]);
    assert_eq!(hub.stats().collisions, 0);
}

#[test]
fn back_to_back_characters_of_two_nodes_do_not_collide() {
    let (mut hub, clock) = manual_hub(1_000_000);
    hub.add_node(Box::new(FakeNode::new("a").send_at(0, &[0x11])));
    hub.add_node(Box::new(FakeNode::new("b").send_at(10_000, &[0x22])));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 40_000, 1_000, &mut sink);
    assert!(sink
        .wire
        .iter()
        .all(|e| !e.flags.collided() && e.line == e.byte));
    assert_eq!(hub.stats().collisions, 0);
}

#[test]
fn a_long_burst_collides_with_every_overlapped_character() {
    let (mut hub, clock) = manual_hub(1_000_000);
    hub.add_node(Box::new(FakeNode::new("a").send_at(0, &[0xFF; 5])));
    // 15 µs..25 µs overlaps a's characters 1 (10..20) and 2 (20..30).
    hub.add_node(Box::new(FakeNode::new("b").send_at(15_000, &[0x0F])));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 80_000, 1_000, &mut sink);
    let collided: Vec<(u16, u64)> = sink
        .wire
        .iter()
        .filter(|e| e.flags.collided())
        .map(|e| (e.node.0, e.start_ns))
        .collect();
    assert_eq!(collided, vec![(0, 10_000), (1, 15_000), (0, 20_000)]);
    assert_eq!(hub.stats().collisions, 2);
}

#[test]
fn disconnected_node_is_reported_and_the_run_goes_on() {
    let (mut hub, clock) = manual_hub(1_000_000);
    let a = FakeNode::new("a").send_at(0, &[1]).send_at(100_000, &[2]);
    let b = FakeNode::new("b");
    let gone = FakeNode::new("gone");
    let (pb, pg) = (b.handle(), gone.handle());
    hub.add_node(Box::new(a));
    hub.add_node(Box::new(b));
    let gid = hub.add_node(Box::new(gone));
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 50_000, 1_000, &mut sink);
    pg.disconnect();
    run_steps(&mut hub, &clock, 200_000, 1_000, &mut sink);
    assert_eq!(pb.received_bytes(), vec![1, 2]);
    assert_eq!(pg.received_bytes(), vec![1]);
    assert_eq!(sink.node_events.len(), 1);
    assert_eq!(sink.node_events[0].node, gid);
    assert!(matches!(
        sink.node_events[0].kind,
        NodeEventKind::Disconnected { .. }
    ));
    assert!(!hub.is_connected(gid));
    assert!(!hub.stats().nodes[2].connected);
}

#[test]
fn unix_socket_disconnect_is_an_event_not_a_crash() {
    let (mut hub, clock) = manual_hub(1_000_000);
    let (peer, ours) = UnixStream::pair().expect("pair");
    let sock = hub.add_node(Box::new(UnixSocketNode::new("qemu", ours).expect("node")));
    let b = FakeNode::new("b");
    let pb = b.handle();
    hub.add_node(Box::new(b));
    hub.add_node(Box::new(FakeNode::new("c").send_at(50_000, &[9])));
    (&peer).write_all(&[0x42]).expect("write");
    drop(peer);
    let mut sink = RecordingSink::default();
    run_steps(&mut hub, &clock, 100_000, 1_000, &mut sink);
    // The byte written before the close still went out, then EOF was reported.
    assert_eq!(pb.received_bytes(), vec![0x42, 9]);
    assert_eq!(sink.node_events.len(), 1);
    assert_eq!(sink.node_events[0].node, sock);
    let NodeEventKind::Disconnected { reason } = &sink.node_events[0].kind;
    assert!(reason.contains("qemu"), "{reason}");
}

/// Answers `q + 1` 100 µs after receiving a byte.
struct Echo {
    pending: Option<(u64, u8)>,
}

impl Responder for Echo {
    fn on_byte(&mut self, rx: RxChar, now_ns: u64) {
        self.pending = Some((now_ns + 100_000, rx.byte.wrapping_add(1)));
    }
    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        if let Some((t, b)) = self.pending {
            if now_ns >= t {
                out.push(b);
                self.pending = None;
            }
        }
    }
    fn next_wakeup_ns(&self) -> Option<u64> {
        self.pending.map(|(t, _)| t)
    }
}

#[test]
fn responder_in_virtual_time() {
    let (mut hub, _clock) = manual_hub(1_000_000);
    let ia = FakeNode::new("ia")
        .send_at(0, &[10])
        .send_at(500_000, &[20]);
    let pia = ia.handle();
    hub.add_node(Box::new(ia));
    hub.add_node(Box::new(ResponderNode::new("mf1", Echo { pending: None })));
    let mut sink = RecordingSink::default();
    let stop = AtomicBool::new(false);
    let end = hub
        .run_until(&stop, Some(2_000_000), &mut sink)
        .expect("run");
    assert_eq!(end, RunEnd::Deadline);
    let rx = pia.received();
    assert_eq!(
        rx.iter().map(|r| r.rx.byte).collect::<Vec<_>>(),
        vec![11, 21]
    );
    // Question ends at 10 µs, answer starts 100 µs later, ends 10 µs after that.
    assert_eq!(rx[0].rx.start_ns, 110_000);
    assert_eq!(rx[0].rx.end_ns, 120_000);
    assert_eq!(
        rx[0].at_ns, 120_000,
        "virtual time delivers exactly at wire end"
    );
    assert_eq!(rx[1].rx.end_ns, 620_000);
    // Without a limit the virtual run ends when nothing is left to happen.
    let end = hub.run_until(&stop, None, &mut sink).expect("run");
    assert_eq!(end, RunEnd::Idle);
}

fn read_exact_timeout(s: &mut UnixStream, n: usize, timeout: Duration) -> Vec<u8> {
    s.set_read_timeout(Some(timeout)).expect("timeout");
    let mut buf = vec![0u8; n];
    s.read_exact(&mut buf).expect("read from hub");
    buf
}

#[test]
fn real_unix_streams_through_the_hub() {
    let mut hub = Hub::new(HubConfig::new(1_000_000)).expect("hub");
    let (mut a_peer, a_hub) = UnixStream::pair().expect("pair");
    let (mut b_peer, b_hub) = UnixStream::pair().expect("pair");
    hub.add_node(Box::new(UnixSocketNode::new("a", a_hub).expect("node")));
    hub.add_node(Box::new(UnixSocketNode::new("b", b_hub).expect("node")));
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = Arc::clone(&stop);
    let th = std::thread::spawn(move || {
        let mut sink = RecordingSink::default();
        let end = hub.run_until(&stop2, None, &mut sink).expect("run");
        (end, sink, hub.stats())
    });
    let question: Vec<u8> = (0..32).collect();
    let t0 = Instant::now();
    a_peer.write_all(&question).expect("write");
    let got = read_exact_timeout(&mut b_peer, 32, Duration::from_secs(5));
    let dt = t0.elapsed();
    assert_eq!(got, question);
    // 32 characters at 1 Mbaud take 320 µs of wire time: the last cannot arrive earlier.
    assert!(dt >= Duration::from_micros(320), "{dt:?}");
    b_peer.write_all(b"ok").expect("write");
    assert_eq!(
        read_exact_timeout(&mut a_peer, 2, Duration::from_secs(5)),
        b"ok"
    );
    drop(a_peer);
    // Wait for the hub to notice a's departure, then stop it.
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let (end, sink, stats) = th.join().expect("hub thread");
    assert_eq!(end, RunEnd::Stopped);
    assert_eq!(sink.wire.len(), 34);
    assert_eq!(stats.nodes[0].tx_chars, 32);
    assert_eq!(stats.nodes[1].rx_chars, 32);
    assert_eq!(sink.node_events.len(), 1, "{:?}", sink.node_events);
    for w in sink.wire[..32].windows(2) {
        assert_eq!(w[0].end_ns, w[1].start_ns);
    }
}

#[test]
fn hub_stops_when_all_nodes_are_gone() {
    let mut hub = Hub::new(HubConfig::new(1_000_000)).expect("hub");
    let (peer, ours) = UnixStream::pair().expect("pair");
    hub.add_node(Box::new(UnixSocketNode::new("a", ours).expect("node")));
    drop(peer);
    let stop = AtomicBool::new(false);
    let mut sink = RecordingSink::default();
    let end = hub
        .run_until(&stop, Some(5_000_000_000), &mut sink)
        .expect("run");
    assert_eq!(end, RunEnd::AllNodesGone);
}

#[test]
fn invalid_config_is_an_error_naming_the_cause() {
    let err = Hub::new(HubConfig::new(0)).err().expect("error");
    assert!(err.to_string().contains("baud"), "{err}");
}
