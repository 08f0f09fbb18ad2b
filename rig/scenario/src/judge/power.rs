//! `estop` and `battery`: the power board judged from what the plant drove and saw on its
//! pins (the e-stop button, the MOSFET gate: [`PowerRecord`]) and from its frames on the bus,
//! never from what it logs about itself.
use bus_protocol::{Address, BatteryReport, EstopState, Message};
use run_format::report::{ms_to_ns, us_to_ns, Assertion};
use run_format::Clock;

use super::Measured;
use crate::power_plant::PowerRecord;

/// How far back a `BatteryReport` may have been taken before it reached the wire: reports are
/// snapshots queued at a change or periodically, sent at the next poll (ns).
const REPORT_AGE_NS: u64 = 30_000_000;

/// The power board's `BatteryReport`s on the wire: (start of the frame, ns; report).
fn reports(m: &Measured<'_>) -> Vec<(u64, BatteryReport)> {
    m.frames
        .iter()
        .filter(|f| f.src == Some(Address::POWER.raw()) && !f.error)
        .filter_map(|f| match bus_protocol::Frame::decode(&f.bytes) {
            Ok(bus_protocol::Frame {
                message: Message::BatteryReport(b),
                ..
            }) => Some((f.start_ns, b)),
            _ => None,
        })
        .collect()
}

/// `measured` (ns of `clock`) against at most `limit_ns`.
fn within(name: String, measured: Option<u64>, limit_ns: u64, clock: Clock) -> Assertion {
    Assertion::time(
        name,
        measured.is_some_and(|v| v <= limit_ns),
        measured,
        &[limit_ns],
        clock,
    )
}

/// The MOSFET's state just before `t_ns` (off before the board first drove it).
fn mosfet_at(record: &PowerRecord, t_ns: u64) -> bool {
    record
        .mosfet
        .iter()
        .take_while(|&&(t, _)| t < t_ns)
        .last()
        .is_some_and(|&(_, on)| on)
}

/// When the chassis stood still after `t_ns` (ns): the first ground-truth sample from which
/// it moves less than 2 µm and 10 µrad to the next (1 mm/s at the 2 ms sampling).
fn stopped_after(m: &Measured<'_>, t_ns: u64) -> Option<u64> {
    let t_us = t_ns / 1000;
    m.truth
        .windows(2)
        .skip_while(|w| w[0].t_us < t_us)
        .find(|w| {
            let d = (w[1].x_mm - w[0].x_mm).hypot(w[1].y_mm - w[0].y_mm);
            d < 0.002 && (w[1].theta_rad - w[0].theta_rad).abs() < 1e-5
        })
        .map(|w| w[0].t_us * 1000)
}

/// Each e-stop press: the MOSFET off within `max_us`, the IA told within `reported_ms`, the
/// MOSFET kept off while pressed, and (with a chassis) the wheels stopped.
pub fn estop(m: &Measured<'_>, max_us: f64, reported_ms: f64) -> Vec<Assertion> {
    let clock = m.clock.clock();
    let max_ns = us_to_ns(max_us);
    let Some(record) = &m.power else {
        return vec![within(
            "the power board's pins were not played (no [power] plant in this run)".into(),
            None,
            max_ns,
            clock,
        )];
    };
    let presses: Vec<(usize, u64)> = record
        .estop
        .iter()
        .enumerate()
        .filter(|(_, &(_, pressed))| pressed)
        .map(|(i, &(t, _))| (i, t))
        .collect();
    if presses.is_empty() {
        return vec![within(
            "an e-stop press to judge ([power] estop has none within the run)".into(),
            None,
            max_ns,
            clock,
        )];
    }
    let reports = reports(m);
    let mut out = Vec::new();
    for (i, t) in presses {
        let at_ms = run_format::clock::ms(t);
        let release = record.estop.get(i + 1).map_or(m.clock.run_ns, |&(r, _)| r);
        let off_after = if mosfet_at(record, t) {
            record
                .mosfet
                .iter()
                .find(|&&(tm, on)| tm >= t && !on)
                .map(|&(tm, _)| tm - t)
        } else {
            Some(0)
        };
        out.push(within(
            format!("e-stop pressed at {at_ms:.3} ms: the MOSFET opens within {max_us} µs"),
            off_after,
            max_ns,
            clock,
        ));
        let heard = reports
            .iter()
            .find(|(tr, b)| *tr >= t && b.estop == EstopState::Pressed && !b.power_on)
            .map(|&(tr, _)| tr - t);
        out.push(within(
            format!(
                "e-stop pressed at {at_ms:.3} ms: the bus master hears it (BatteryReport, e-stop pressed, power off) within {reported_ms} ms"
            ),
            heard,
            ms_to_ns(reported_ms),
            clock,
        ));
        let back_on = record
            .mosfet
            .iter()
            .filter(|&&(tm, on)| tm > t && tm < release && on)
            .count();
        out.push(Assertion {
            name: format!(
                "e-stop pressed at {at_ms:.3} ms: the MOSFET stays off while the button is pressed"
            ),
            passed: back_on == 0,
            measured: (back_on as u64).into(),
            limit: 0.into(),
            unit: "times on".into(),
            clock: None,
        });
        if !m.truth.is_empty() {
            let stopped = stopped_after(m, t).filter(|&s| s < release);
            out.push(Assertion::time(
                format!(
                    "e-stop pressed at {at_ms:.3} ms: the wheels stop (ground truth) before the release"
                ),
                stopped.is_some(),
                stopped.map(|s| s - t),
                &[release - t],
                clock,
            ));
        }
    }
    out
}

/// Every `BatteryReport` gives the pack's voltage within `tolerance_mv` of one the plant put
/// on the pin in the [`REPORT_AGE_NS`] before it.
pub fn battery(m: &Measured<'_>, tolerance_mv: f64) -> Assertion {
    let reports = reports(m);
    let pack = m.power.as_ref().map_or(&[][..], |r| &r.pack_mv[..]);
    let worst = reports
        .iter()
        .map(|&(t, b)| {
            pack.iter()
                .filter(|&&(tp, _)| tp <= t && tp + REPORT_AGE_NS >= t)
                .map(|&(_, mv)| (f64::from(b.voltage_mv) - mv).abs())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(None, |w: Option<f64>, d| Some(w.map_or(d, |w| w.max(d))));
    let worst = worst.filter(|w| w.is_finite());
    Assertion {
        name: format!(
            "the power board reports the pack's voltage within {tolerance_mv} mV ({} reports)",
            reports.len()
        ),
        passed: worst.is_some_and(|w| w <= tolerance_mv),
        measured: worst.map_or(serde_json::Value::Null, Into::into),
        limit: tolerance_mv.into(),
        unit: "mV".into(),
        clock: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceFrame;

    fn report_frame(t_ms: u64, mv: u16, estop: EstopState, power_on: bool) -> TraceFrame {
        let msg = BatteryReport {
            voltage_mv: mv,
            estop,
            power_on,
        };
        let bytes = bus_protocol::Frame::new(Address::POWER, Address::IA, msg)
            .to_bytes()
            .unwrap()
            .to_vec();
        let start = t_ms * 1_000_000;
        TraceFrame {
            bytes,
            ..TraceFrame::on_bus("power", 0x10, 0, start, start + 120_000)
        }
    }

    fn record() -> PowerRecord {
        PowerRecord {
            estop: vec![(100_000_000, true), (300_000_000, false)],
            mosfet: vec![(1_000_000, true), (100_120_000, false)],
            low_battery: vec![],
            pack_mv: (0..40).map(|i| (i * 10_000_000, 16_800.0)).collect(),
        }
    }

    #[test]
    fn a_press_is_judged_from_the_pins_and_the_wire() {
        let frames = [
            report_frame(50, 16_799, EstopState::Released, true),
            report_frame(105, 16_799, EstopState::Pressed, false),
        ];
        let mut m = Measured::nothing();
        m.frames = &frames;
        m.clock.run_ns = 400_000_000;
        m.power = Some(record());
        let a = estop(&m, 1000.0, 20.0);
        assert_eq!(a.len(), 3, "{a:#?}");
        assert!(a.iter().all(|a| a.passed), "{a:#?}");
        assert_eq!(a[0].measured, 120_000);
        assert_eq!(a[1].measured, 5_000_000);
        assert_eq!(rig_reports::summary::measured_text(&a[0]), "120 µs");
        assert_eq!(rig_reports::summary::measured_text(&a[1]), "5 ms");
        // Too slow a MOSFET, a report never sent, the MOSFET back on while pressed: each fails.
        let mut slow = record();
        slow.mosfet[1].0 = 101_500_000;
        slow.mosfet.push((200_000_000, true));
        m.power = Some(slow);
        m.frames = &frames[..1];
        let a = estop(&m, 1000.0, 20.0);
        assert!(a.iter().all(|a| !a.passed), "{a:#?}");
        assert_eq!(a[0].measured, 1_500_000);
    }

    #[test]
    fn no_press_or_no_plant_fails() {
        let mut m = Measured::nothing();
        assert!(!estop(&m, 1000.0, 20.0)[0].passed);
        m.power = Some(PowerRecord::default());
        assert!(!estop(&m, 1000.0, 20.0)[0].passed);
    }

    #[test]
    fn a_wrong_voltage_fails_and_names_the_difference() {
        let frames = [
            report_frame(50, 16_790, EstopState::Released, true),
            report_frame(150, 16_700, EstopState::Released, true),
        ];
        let mut m = Measured::nothing();
        m.frames = &frames;
        m.power = Some(record());
        let a = battery(&m, 50.0);
        assert!(!a.passed);
        assert_eq!(a.measured, 100.0);
        assert!(battery(&m, 100.0).passed);
        m.frames = &[];
        assert!(!battery(&m, 50.0).passed, "no report at all");
    }
}
