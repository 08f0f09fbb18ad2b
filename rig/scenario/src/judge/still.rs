//! `others-still`: every servo no order moves (and the rig can see) stays within a tolerance of
//! its initial position.
use run_format::report::Assertion;

use super::Measured;
use crate::spec::Scenario;

/// One assertion per judged servo: its worst distance from where it started.
pub fn judge(scenario: &Scenario, m: &Measured<'_>, position_tolerance: u16) -> Vec<Assertion> {
    let moved = scenario.moved_servos();
    let judged = |id: &u8| !moved.contains(id) && !scenario.unobserved_servos.contains(id);
    m.initial
        .iter()
        .filter(|(id, _)| judged(id))
        .map(|&(id, initial)| {
            let worst = m
                .samples
                .iter()
                .filter(|s| s.id == id)
                .map(|s| s.position.abs_diff(initial))
                .max()
                .unwrap_or(0);
            Assertion {
                name: format!("servo {id} does not move"),
                passed: worst <= position_tolerance,
                measured: worst.into(),
                limit: position_tolerance.into(),
                unit: position_unit(scenario, id).into(),
                clock: None,
            }
        })
        .collect()
}

/// The unit of servo `id`'s positions.
fn position_unit(scenario: &Scenario, id: u8) -> &'static str {
    match scenario.servos.iter().find(|s| s.id == id).map(|s| s.kind) {
        Some(crate::spec::ServoKind::Pwm) => "steps of 0.1 µs",
        Some(crate::spec::ServoKind::Ax12) => "AX-12 steps",
        None => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::judge::ServoSample;

    #[test]
    fn a_servo_no_order_moves_that_drifts_fails_with_its_worst_distance() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../specs/servo-move-seed.toml");
        let spec = Scenario::parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        // The seed moves 12, 17 and 38; 10 and 36 must stay.
        let initial = [(10, 15000), (12, 15000), (36, 300)];
        let samples = [
            ServoSample {
                t_us: 10,
                id: 36,
                position: 303,
            },
            ServoSample {
                t_us: 20,
                id: 36,
                position: 309,
            },
            ServoSample {
                t_us: 30,
                id: 12,
                position: 9000,
            },
        ];
        let mut m = Measured::nothing();
        m.initial = &initial;
        m.samples = &samples;
        let a = judge(&spec, &m, 5);
        let names: Vec<_> = a.iter().map(|a| (a.name.as_str(), a.passed)).collect();
        assert_eq!(
            names,
            [
                ("servo 10 does not move", true),
                ("servo 36 does not move", false)
            ]
        );
        assert_eq!(a[1].measured, 9);
        assert_eq!(a[1].unit, "AX-12 steps");
    }
}
