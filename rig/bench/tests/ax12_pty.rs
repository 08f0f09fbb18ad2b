//! `rig ax12 --port`: the AX-12 models served on a serial port, checked from the other end of a
//! pty by a Dynamixel 1.0 client (the firmware's own codec), as a real MF board would drive
//! them through a USB half-duplex adapter. Behaviour per the ROBOTIS e-manual: status return
//! level, silence on broadcast, checksum errors, REG_WRITE/ACTION, SYNC_WRITE.
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use dynamixel::{addr, Command, ErrorFlags, InstructionPacket, StatusDecoder, StatusPacket};
use rig_bench::ax12_server::Ax12Server;
use rig_bench::serial::{self, SerialSettings};
use rig_bench::BenchError;
use serialport::{SerialPort, TTYPort};

/// A server on the pty's slave side, opened by path as `rig ax12 --port` opens an adapter.
struct Bench {
    client: TTYPort,
    /// Bytes the client wrote, status packets it heard.
    sent: u64,
    heard: u64,
    stop: Arc<AtomicBool>,
    server: Option<std::thread::JoinHandle<Result<Ax12Server, BenchError>>>,
}

impl Bench {
    fn start(ids: &[u8]) -> Bench {
        let (mut client, slave) = TTYPort::pair().expect("a pty pair");
        let path = slave.name().expect("the pty has a path");
        drop(slave);
        let mut opened = serial::open(&SerialSettings::new(&path, 1_000_000)).expect("opens");
        // The server holds the port: a second program is refused, naming the port.
        let busy = serial::open(&SerialSettings::new(&path, 1_000_000)).unwrap_err();
        assert!(matches!(busy, BenchError::Busy { .. }), "{busy}");
        assert!(busy.to_string().contains("the port is busy"), "{busy}");
        assert!(
            matches!(opened.low_latency, serial::LowLatency::Unsupported(_)),
            "a pty has no low-latency setting: {:?}",
            opened.low_latency
        );
        client.set_timeout(Duration::from_millis(5)).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let bus = emulators::Ax12Bus::with_ids(ids);
        let server = std::thread::spawn(move || {
            let mut server = Ax12Server::new(bus, false);
            server.serve(&mut opened.port, std::path::Path::new(&path), &flag)?;
            Ok(server)
        });
        Bench {
            client,
            sent: 0,
            heard: 0,
            stop,
            server: Some(server),
        }
    }

    /// Sends `bytes`; returns the status packets heard within `listen`.
    fn ask_raw(&mut self, bytes: &[u8], listen: Duration) -> Vec<StatusPacket> {
        self.client.write_all(bytes).unwrap();
        self.sent += bytes.len() as u64;
        let mut decoder = StatusDecoder::new();
        let mut got = Vec::new();
        let deadline = Instant::now() + listen;
        let mut buf = [0u8; 64];
        while Instant::now() < deadline {
            match self.client.read(&mut buf) {
                Ok(n) => {
                    for &b in &buf[..n] {
                        let mut ev = decoder.push(b);
                        while let Some(e) = ev {
                            got.push(e.expect("a well-formed status packet"));
                            ev = decoder.poll();
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("client read: {e}"),
            }
        }
        self.heard += got.len() as u64;
        got
    }

    fn ask(&mut self, packet: &InstructionPacket) -> Vec<StatusPacket> {
        let mut buf = [0u8; dynamixel::MAX_PACKET];
        let n = packet.encode(&mut buf).unwrap();
        self.ask_raw(&buf[..n], Duration::from_millis(40))
    }

    fn read_u16(&mut self, id: u8, address: u8) -> u16 {
        let st = self.ask(&InstructionPacket::read(id, address, 2));
        assert_eq!(st.len(), 1, "one answer to READ of servo {id}: {st:?}");
        st[0].param_u16(0).expect("two bytes")
    }

    fn stop(mut self) -> Ax12Server {
        self.stop.store(true, Ordering::Relaxed);
        self.server.take().unwrap().join().unwrap().expect("served")
    }
}

#[test]
fn a_dynamixel_client_on_the_other_end_sees_the_e_manuals_servos() {
    let mut bench = Bench::start(&[7, 8]);

    // PING is answered by the servo named, with no error.
    let st = bench.ask(&InstructionPacket::ping(7));
    assert_eq!(st.len(), 1, "{st:?}");
    assert_eq!((st[0].id, st[0].error), (7, ErrorFlags::NONE));
    // A servo that is not there stays silent.
    assert!(bench.ask(&InstructionPacket::ping(9)).is_empty());
    // A broadcast is executed by all and answered by none.
    assert!(bench
        .ask(&InstructionPacket::ping(dynamixel::BROADCAST_ID))
        .is_empty());

    // WRITE is answered (status return level 2) and lands in the control table.
    let goal = 600u16.to_le_bytes();
    let st = bench.ask(&InstructionPacket::write(7, addr::GOAL_POSITION, &goal).unwrap());
    assert_eq!(st.len(), 1, "{st:?}");
    assert_eq!(bench.read_u16(7, addr::GOAL_POSITION), 600);

    // A corrupted checksum: the servo answers with the checksum error flag.
    let mut buf = [0u8; dynamixel::MAX_PACKET];
    let n = InstructionPacket::read(8, addr::PRESENT_POSITION, 2)
        .encode(&mut buf)
        .unwrap();
    buf[n - 1] ^= 0x55;
    let st = bench.ask_raw(&buf[..n], Duration::from_millis(40));
    assert_eq!(st.len(), 1, "{st:?}");
    assert!(
        st[0].error.contains(ErrorFlags::CHECKSUM),
        "{:?}",
        st[0].error
    );

    // REG_WRITE waits for ACTION.
    let before = bench.read_u16(8, addr::GOAL_POSITION);
    let reg = InstructionPacket {
        id: 8,
        command: Command::RegWrite {
            address: addr::GOAL_POSITION,
            data: heapless::Vec::from_slice(&300u16.to_le_bytes()).unwrap(),
        },
    };
    assert_eq!(bench.ask(&reg).len(), 1);
    assert_eq!(
        bench.read_u16(8, addr::GOAL_POSITION),
        before,
        "not before ACTION"
    );
    let action = InstructionPacket {
        id: dynamixel::BROADCAST_ID,
        command: Command::Action,
    };
    assert!(bench.ask(&action).is_empty(), "ACTION is a broadcast");
    assert_eq!(bench.read_u16(8, addr::GOAL_POSITION), 300);

    // SYNC_WRITE moves both, silently.
    let (a, b) = (100u16.to_le_bytes(), 900u16.to_le_bytes());
    let sync = InstructionPacket::sync_write(addr::GOAL_POSITION, 2, &[(7, &a), (8, &b)]).unwrap();
    assert!(bench.ask(&sync).is_empty());
    assert_eq!(bench.read_u16(7, addr::GOAL_POSITION), 100);
    assert_eq!(bench.read_u16(8, addr::GOAL_POSITION), 900);

    // Status return level 0: only PING is answered.
    // The level applies at once, to the WRITE that sets it too (emulators::ax12's reply rule).
    assert!(bench
        .ask(&InstructionPacket::write(7, addr::STATUS_RETURN_LEVEL, &[0]).unwrap())
        .is_empty());
    assert!(bench
        .ask(&InstructionPacket::read(7, addr::GOAL_POSITION, 2))
        .is_empty());
    assert_eq!(bench.ask(&InstructionPacket::ping(7)).len(), 1);

    let (sent, heard) = (bench.sent, bench.heard);
    let server = bench.stop();
    let stats = server.stats();
    assert_eq!(stats.bytes_in, sent, "{stats:?}");
    assert_eq!(stats.replies, heard, "{stats:?}");
    assert_eq!(stats.echo_dropped, 0);
}

#[test]
fn a_missing_port_is_named_with_the_fix() {
    let e = serial::open(&SerialSettings::new("/dev/ttyUSB-not-here", 1_000_000)).unwrap_err();
    assert!(matches!(e, BenchError::Missing { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.starts_with("/dev/ttyUSB-not-here: no such serial port")
            && text.contains("/dev/serial/by-id"),
        "{text}"
    );
}

#[test]
fn rts_driver_enable_on_a_port_without_rs485_mode_is_refused_with_the_fix() {
    let (_client, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    let mut s = SerialSettings::new(&path, 115_200);
    s.rts_driver_enable = true;
    let e = serial::open(&s).unwrap_err();
    assert!(matches!(e, BenchError::NoRs485 { .. }), "{e}");
    assert!(e.to_string().contains("drop `rts_driver_enable`"), "{e}");
}

#[test]
fn echo_of_our_own_replies_is_dropped_and_a_foreign_byte_is_not() {
    let mut server = Ax12Server::new(emulators::Ax12Bus::with_ids(&[7]), true);
    let mut buf = [0u8; 16];
    let n = InstructionPacket::ping(7).encode(&mut buf).unwrap();
    server.on_read(&buf[..n], 0);
    let reply = server.due(10_000);
    assert!(!reply.is_empty());
    // The adapter hears the reply: it must not reach the servos as bus traffic.
    server.on_read(&reply, 10_100);
    assert_eq!(server.stats().echo_dropped, reply.len() as u64);
    assert_eq!(server.bus().decode_errors().len(), 0);
    // A PING again: answered, so the echo did not desynchronise the decoder.
    server.on_read(&buf[..n], 20_000);
    assert!(!server.due(30_000).is_empty());
    // A byte that is not the expected echo is taken as traffic.
    server.on_read(&[0x42], 30_100);
    assert_eq!(server.stats().echo_mismatches, 1);
}
