//! Round trips, run isolation, run discovery, the hub sink, two processes, panic cleanup.

use std::process::Command;
use std::time::Duration;

use bus_hub::{FakeNode, Hub, HubConfig, ManualClock};
use fabric::{
    list_runs, ActuatorCommand, Fabric, PlantServos, RunInfo, RunName, ServoState, Topic,
    WaitPolicy, WirePublisherSink, WireSample, WIRE_KIND_CHAR, WIRE_KIND_NODE_GONE,
};

const T: Duration = Duration::from_secs(10);

fn run(prefix: &str) -> RunName {
    // Unique per test (tests run in parallel threads of one process, and in other processes).
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    RunName::unique(&format!("t{prefix}{n}")).expect("run name")
}

#[test]
fn round_trip_of_every_payload_type() {
    let r = run("rt");
    let fab = Fabric::open(&r, "test").expect("fabric");

    let wire_sub = fab.subscriber::<WireSample>(&Topic::Wire).expect("sub");
    let wire_pub = fab.publisher::<WireSample>(&Topic::Wire).expect("pub");
    let w = WireSample {
        start_ns: 10,
        end_ns: 10_010,
        node: 3,
        byte: 0xA5,
        line: 0x25,
        flags: 1,
        ..WireSample::default()
    };
    assert_eq!(wire_pub.send(w).expect("send"), 1);
    assert_eq!(wire_sub.recv_timeout(T).expect("recv"), Some(w));

    let topic = Topic::actuators("mf1").expect("topic");
    let act_sub = fab.subscriber::<ActuatorCommand>(&topic).expect("sub");
    let act_pub = fab.publisher::<ActuatorCommand>(&topic).expect("pub");
    let a = ActuatorCommand {
        seq: 7,
        t_ns: 123,
        pwm_us: [1000, 1500, 2000, 0, 0, 1200],
        enabled_mask: 0b10_0111,
        _pad: [0; 3],
    };
    act_pub.send(a).expect("send");
    assert_eq!(act_sub.recv_timeout(T).expect("recv"), Some(a));

    let plant_sub = fab
        .subscriber::<PlantServos>(&Topic::PlantServos)
        .expect("sub");
    let plant_pub = fab
        .publisher::<PlantServos>(&Topic::PlantServos)
        .expect("pub");
    let mut p = PlantServos {
        t_ns: 1_000_000,
        count: 2,
        ..PlantServos::default()
    };
    p.servos[0] = ServoState {
        id: 12,
        position: 1500,
        goal: 1600,
        moving: 1,
        _pad: [0; 2],
    };
    p.servos[1] = ServoState {
        id: 17,
        position: 512,
        goal: 512,
        moving: 0,
        _pad: [0; 2],
    };
    plant_pub.send(p).expect("send");
    let got = plant_sub.recv_timeout(T).expect("recv").expect("sample");
    assert_eq!(got, p);
    assert_eq!(got.valid().len(), 2);
    assert_eq!(got.valid()[1].id, 17);

    // The run service exists only once announced.
    let err = fab
        .subscriber::<RunInfo>(&Topic::Run)
        .err()
        .expect("not announced");
    assert!(err.to_string().contains("announced"), "{err}");
    let ann = fab
        .announce_run(&["ia".to_string(), "mf1".to_string()], 1_000_000)
        .expect("announce");
    let run_sub = fab.subscriber::<RunInfo>(&Topic::Run).expect("sub");
    ann.refresh().expect("refresh");
    let info = run_sub.recv_timeout(T).expect("recv").expect("run info");
    assert_eq!(info.baud, 1_000_000);
    assert_eq!(info.node_count, 2);
    assert_eq!(info.node_name(1), Some("mf1"));
    assert_eq!(info.node_name(2), None);
    assert_eq!(info, ann.description().to_info());
    assert_eq!(wire_sub.try_recv().expect("recv"), None);
}

#[test]
fn late_subscriber_gets_history_on_history_services() {
    let r = run("hist");
    let fab = Fabric::open(&r, "test").expect("fabric");
    let topic = Topic::actuators("mf2").expect("topic");
    let p = fab.publisher::<ActuatorCommand>(&topic).expect("pub");
    p.send(ActuatorCommand {
        seq: 1,
        ..ActuatorCommand::default()
    })
    .expect("send");
    let s = fab.subscriber::<ActuatorCommand>(&topic).expect("sub");
    p.refresh().expect("refresh");
    assert_eq!(s.recv_timeout(T).expect("recv").map(|c| c.seq), Some(1));
}

#[test]
fn services_of_two_runs_do_not_mix() {
    let (ra, rb) = (run("mixa"), run("mixb"));
    let fa = Fabric::open(&ra, "a").expect("fabric");
    let fb = Fabric::open(&rb, "b").expect("fabric");
    let sub_a = fa.subscriber::<WireSample>(&Topic::Wire).expect("sub");
    let sub_b = fb.subscriber::<WireSample>(&Topic::Wire).expect("sub");
    let pub_a = fa.publisher::<WireSample>(&Topic::Wire).expect("pub");
    let pub_b = fb.publisher::<WireSample>(&Topic::Wire).expect("pub");
    pub_a
        .send(WireSample {
            byte: 0xAA,
            ..WireSample::default()
        })
        .expect("send");
    pub_b
        .send(WireSample {
            byte: 0xBB,
            ..WireSample::default()
        })
        .expect("send");
    assert_eq!(
        sub_a.recv_timeout(T).expect("recv").map(|s| s.byte),
        Some(0xAA)
    );
    assert_eq!(
        sub_b.recv_timeout(T).expect("recv").map(|s| s.byte),
        Some(0xBB)
    );
    assert_eq!(
        sub_a.recv_timeout(Duration::from_millis(20)).expect("recv"),
        None
    );
    assert_eq!(
        sub_b.recv_timeout(Duration::from_millis(20)).expect("recv"),
        None
    );
    assert_ne!(Topic::Wire.service_name(&ra), Topic::Wire.service_name(&rb));
}

#[test]
fn announced_runs_are_listed_and_described_until_dropped() {
    let r = run("list");
    let fab = Fabric::open(&r, "hub").expect("fabric");
    let nodes = vec!["ia".to_string(), "mf1".to_string(), "power".to_string()];
    let ann = fab.announce_run(&nodes, 115_200).expect("announce");
    // Another announcement of the same run name is refused.
    let again = Fabric::open(&r, "other").expect("fabric");
    let err = again.announce_run(&nodes, 115_200).err().expect("refused");
    assert!(err.to_string().contains("already in use"), "{err}");

    let runs = list_runs().expect("list");
    let me = runs.iter().find(|d| d.run == r).expect("listed");
    assert_eq!(me.nodes, nodes);
    assert_eq!(me.baud, 115_200);
    assert_eq!(me.pid, std::process::id());
    assert_eq!(me.node_label(2), "power");
    assert_eq!(me.node_label(9), "#9");

    let tap = Fabric::open(&r, "tap").expect("fabric");
    assert_eq!(tap.describe_run(&r).expect("describe"), *ann.description());

    drop(ann);
    assert!(!list_runs().expect("list").iter().any(|d| d.run == r));
    let err = tap.describe_run(&r).expect_err("gone");
    assert!(err.to_string().contains("is the run live"), "{err}");
}

#[test]
fn invalid_names_are_rejected_with_the_cause() {
    let err = RunName::new("a/b").expect_err("error");
    assert!(err.to_string().contains("a/b"), "{err}");
    assert!(RunName::new("").is_err());
    assert!(Topic::actuators("mf 1").is_err());
}

#[test]
fn hub_wire_events_are_published() {
    let r = run("sink");
    let fab = Fabric::open(&r, "hub").expect("fabric");
    let sub = fab.subscriber::<WireSample>(&Topic::Wire).expect("sub");
    let mut sink = WirePublisherSink::new(&fab).expect("sink");
    assert_eq!(sink.publisher().subscriber_count(), 1);

    let clock = ManualClock::new();
    let mut hub = Hub::with_clock(HubConfig::new(1_000_000), Box::new(clock.clone())).expect("hub");
    hub.add_node(Box::new(FakeNode::new("ia").send_at(0, &[1, 2])));
    let mf1 = FakeNode::new("mf1");
    let handle = mf1.handle();
    hub.add_node(Box::new(mf1));
    hub.step(&mut sink);
    clock.set_ns(20_000);
    hub.step(&mut sink);
    handle.disconnect();
    clock.set_ns(30_000);
    hub.step(&mut sink);
    hub.step(&mut sink);

    let mut got = Vec::new();
    while got.len() < 3 {
        match sub.recv_timeout(T).expect("recv") {
            Some(s) => got.push(s),
            None => break,
        }
    }
    assert_eq!(sink.published(), 3);
    assert_eq!(got.len(), 3, "{got:?}");
    assert_eq!(
        (got[0].kind, got[0].byte, got[0].end_ns),
        (WIRE_KIND_CHAR, 1, 10_000)
    );
    assert_eq!(got[1].to_event().start_ns, 10_000);
    assert!(got[1].sent_mono_ns > 0);
    assert_eq!((got[2].kind, got[2].node), (WIRE_KIND_NODE_GONE, 1));
}

#[test]
fn ports_are_released_when_a_test_panics() {
    let r = run("panic");
    let r2 = r.clone();
    let res = std::panic::catch_unwind(move || {
        let fab = Fabric::open(&r2, "doomed").expect("fabric");
        let _ann = fab
            .announce_run(&["x".to_string()], 9600)
            .expect("announce");
        let _p = fab.publisher::<WireSample>(&Topic::Wire).expect("pub");
        assert!(list_runs().expect("list").iter().any(|d| d.run == r2));
        panic!("deliberate panic with live ports");
    });
    assert!(res.is_err());
    assert!(
        !list_runs().expect("list").iter().any(|d| d.run == r),
        "the run service must be gone after unwinding"
    );
}

const CHILD_ENV: &str = "FABRIC_TEST_CHILD_RUN";
const N_WIRE: u8 = 10;

/// The child side of `two_processes_see_each_others_samples` (does nothing when run directly).
#[test]
#[ignore = "child process of two_processes_see_each_others_samples"]
fn child_process_entry() {
    let Ok(run_name) = std::env::var(CHILD_ENV) else {
        return;
    };
    let r = RunName::new(&run_name).expect("run name");
    let fab = Fabric::open(&r, "child").expect("fabric");
    let wire = fab
        .subscriber::<WireSample>(&Topic::Wire)
        .expect("sub")
        .with_policy(WaitPolicy::RELAXED);
    let act = fab
        .publisher::<ActuatorCommand>(&Topic::actuators("mf1").expect("topic"))
        .expect("pub");
    let mut sum = 0u64;
    for _ in 0..N_WIRE {
        let s = wire
            .recv_timeout(T)
            .expect("recv")
            .expect("wire sample from the parent");
        sum += u64::from(s.byte);
    }
    act.send(ActuatorCommand {
        seq: sum,
        pwm_us: [1500; 6],
        ..ActuatorCommand::default()
    })
    .expect("send");
    // Stay until the parent acknowledges, so our sample is read while we are alive.
    let ack = wire
        .recv_timeout(T)
        .expect("recv")
        .expect("ack from the parent");
    assert_eq!(ack.kind, WIRE_KIND_NODE_GONE);
}

#[test]
fn two_processes_see_each_others_samples() {
    let r = run("2p");
    let fab = Fabric::open(&r, "parent").expect("fabric");
    let wire = fab.publisher::<WireSample>(&Topic::Wire).expect("pub");
    let act = fab
        .subscriber::<ActuatorCommand>(&Topic::actuators("mf1").expect("topic"))
        .expect("sub");
    let exe = std::env::current_exe().expect("current exe");
    let mut child = Command::new(exe)
        .args([
            "--exact",
            "child_process_entry",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, r.as_str())
        .spawn()
        .expect("spawn child");
    wire.wait_for_subscribers(1, T).expect("child subscribed");
    for b in 1..=N_WIRE {
        wire.send(WireSample {
            byte: b,
            ..WireSample::default()
        })
        .expect("send");
    }
    let cmd = act
        .recv_timeout(T)
        .expect("recv")
        .expect("command from the child");
    assert_eq!(cmd.seq, (1..=u64::from(N_WIRE)).sum::<u64>());
    assert_eq!(cmd.pwm_us, [1500; 6]);
    wire.send(WireSample {
        kind: WIRE_KIND_NODE_GONE,
        ..WireSample::default()
    })
    .expect("ack");
    let status = child.wait().expect("child exit");
    assert!(status.success(), "child failed: {status}");
}
