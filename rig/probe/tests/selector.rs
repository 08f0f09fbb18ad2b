//! `--probe VID:PID[:SERIAL]` and choosing among the attached probes: no probe, several and
//! none selected, a selection that matches nothing, each a clear error.
use rig_probe::{selector::select, ProbeError, ProbeInfo, Selector};

fn probe(vid: u16, pid: u16, serial: Option<&str>) -> ProbeInfo {
    ProbeInfo {
        vid,
        pid,
        serial: serial.map(str::to_string),
        name: "CMSIS-DAP".into(),
    }
}

#[test]
fn selectors_parse_hex_ids_and_an_optional_serial() {
    let s: Selector = "0d28:0204".parse().unwrap();
    assert_eq!((s.vid, s.pid, s.serial), (0x0d28, 0x0204, None));
    let s: Selector = "1366:0105:000123456".parse().unwrap();
    assert_eq!(
        (s.vid, s.pid, s.serial.as_deref()),
        (0x1366, 0x0105, Some("000123456"))
    );
    for bad in ["", "0d28", "0d28:", "xyz:0204", "0d28:12345", "0d28:0204:"] {
        let err = bad.parse::<Selector>().unwrap_err();
        assert!(err.to_string().contains("VID:PID[:SERIAL]"), "{bad}: {err}");
    }
}

#[test]
fn no_probe_is_an_error_that_says_to_plug_one_in() {
    let err = select(&[], None).unwrap_err();
    assert!(matches!(err, ProbeError::NoProbe));
    assert!(err.to_string().contains("no debug probe is attached"));
    let s: Selector = "0d28:0204".parse().unwrap();
    assert!(matches!(
        select(&[], Some(&s)).unwrap_err(),
        ProbeError::NoProbe
    ));
}

#[test]
fn several_probes_need_a_selection_and_the_error_lists_them() {
    let probes = [
        probe(0x0d28, 0x0204, Some("A1")),
        probe(0x0483, 0x3748, None),
    ];
    let err = select(&probes, None).unwrap_err();
    assert!(matches!(&err, ProbeError::SeveralProbes { attached } if attached.len() == 2));
    let message = err.to_string();
    assert!(
        message.contains("0d28:0204:A1") && message.contains("0483:3748"),
        "{message}"
    );
    assert!(message.contains("--probe"), "{message}");
    let s: Selector = "0483:3748".parse().unwrap();
    assert_eq!(select(&probes, Some(&s)).unwrap(), &probes[1]);
}

#[test]
fn a_selection_matching_nothing_or_two_probes_is_refused() {
    let probes = [
        probe(0x0d28, 0x0204, Some("A1")),
        probe(0x0d28, 0x0204, Some("B2")),
    ];
    let s: Selector = "0d28:0204".parse().unwrap();
    assert!(matches!(
        select(&probes, Some(&s)).unwrap_err(),
        ProbeError::SeveralProbes { .. }
    ));
    let s: Selector = "0d28:0204:B2".parse().unwrap();
    assert_eq!(select(&probes, Some(&s)).unwrap(), &probes[1]);
    let s: Selector = "0d28:0204:C3".parse().unwrap();
    let err = select(&probes, Some(&s)).unwrap_err();
    assert!(matches!(err, ProbeError::ProbeNotFound { .. }), "{err:?}");
    assert!(err.to_string().contains("0d28:0204:C3"));
}
