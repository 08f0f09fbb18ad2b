//! What every motion judge shares: the rest thresholds, angle wrapping, rounding, and the
//! shape of an assertion.
use run_format::report::Assertion;

/// An angle wrapped to (-π, π].
pub(super) fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if a <= -std::f64::consts::PI {
        a + tau
    } else {
        a
    }
}

/// How close to its final pose the chassis must stay to be at rest (mm, rad).
pub const REST_MM: f64 = 0.5;
/// See [`REST_MM`].
pub const REST_RAD: f64 = 0.002;

/// One assertion of the motion judges.
pub(super) fn assertion(
    name: String,
    passed: bool,
    measured: serde_json::Value,
    limit: f64,
    unit: &'static str,
) -> Assertion {
    Assertion {
        name,
        passed,
        measured,
        limit: limit.into(),
        unit: unit.into(),
        clock: None,
    }
}

/// A time assertion of the motion judges: `measured` (whole ns, or a text saying why there is
/// none) against `limit_ns`, on the virtual clock (the chassis runs only there).
pub(super) fn time_assertion(
    name: String,
    passed: bool,
    measured: serde_json::Value,
    limit_ns: u64,
) -> Assertion {
    Assertion {
        name,
        passed,
        measured,
        limit: limit_ns.into(),
        unit: run_format::report::NS.into(),
        clock: Some(run_format::Clock::Virtual),
    }
}

/// `v` rounded to `1 / per` (`per` = 1000: to the thousandth).
pub(super) fn round(v: f64, per: f64) -> f64 {
    (v * per).round() / per
}
