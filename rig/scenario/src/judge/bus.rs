//! `no-bus-errors`: no decode errors, collisions or answer timeouts on the bus.
use run_format::report::{Assertion, BusHealth};

/// One assertion per kind of error.
pub fn judge(b: &BusHealth) -> Vec<Assertion> {
    [
        ("decode errors", b.decode_errors as u64),
        ("collisions", b.collisions),
        ("answer timeouts", b.timeouts as u64),
    ]
    .into_iter()
    .map(|(what, n)| Assertion {
        name: format!("no {what} on the bus"),
        passed: n == 0,
        measured: n.into(),
        limit: 0.into(),
        unit: String::new(),
        clock: None,
    })
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_of_error_fails_its_own_assertion() {
        let clean = judge(&BusHealth::default());
        assert_eq!(clean.len(), 3);
        assert!(clean.iter().all(|a| a.passed));
        let b = BusHealth {
            collisions: 2,
            ..Default::default()
        };
        let a = judge(&b);
        let failed: Vec<_> = a.iter().filter(|a| !a.passed).map(|a| &a.name).collect();
        assert_eq!(failed, ["no collisions on the bus"]);
        assert_eq!(a[1].measured, 2);
    }
}
