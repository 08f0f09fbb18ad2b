//! Wall contact: when the chassis first touched a table border (the model's contact times,
//! ground truth), and what a `blocked` report is measured from: the stuck encoder when the
//! spec breaks one (the cause then, whether or not the robot reaches a wall later), else the
//! first wall contact.

/// The first wall contact (run ms), from the model's contact times (run µs, in time order).
pub fn first_contact_ms(contacts_us: &[u64]) -> Option<f64> {
    contacts_us.first().map(|&t| t as f64 / 1e3)
}

/// What should make the board report blocked (run ms): the stuck encoder, else the wall.
pub fn blocking_cause_ms(
    encoder_stuck_ms: Option<f64>,
    wall_contact_ms: Option<f64>,
) -> Option<f64> {
    encoder_stuck_ms.or(wall_contact_ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_contact_counts() {
        assert_eq!(first_contact_ms(&[1_234_500, 1_300_000]), Some(1234.5));
        assert_eq!(first_contact_ms(&[]), None);
    }

    #[test]
    fn a_stuck_encoder_is_the_cause_before_any_wall() {
        assert_eq!(blocking_cause_ms(Some(1000.0), Some(1500.0)), Some(1000.0));
        assert_eq!(blocking_cause_ms(Some(1600.0), Some(1500.0)), Some(1600.0));
        assert_eq!(blocking_cause_ms(None, Some(1500.0)), Some(1500.0));
        assert_eq!(blocking_cause_ms(None, None), None);
    }
}
