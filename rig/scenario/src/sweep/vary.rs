//! A sweep's seeded variations of one scenario: where the robot starts, when the e-stop is
//! pressed, the chassis's noise seed. Seed 0 is the spec as written; every other seed moves
//! each varied value by a uniform amount within its jitter, from the plant's one generator
//! (`emulators::rng`), so a seed names the same run on every machine.
use emulators::rng::SplitMix64;

use crate::spec::Scenario;

/// How much each seed may move what it varies.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Variation {
    /// The chassis's start position, ± mm in x and in y.
    pub start_mm: f64,
    /// The chassis's start heading, ± mrad.
    pub heading_mrad: f64,
    /// Each e-stop change of `[power]`, ± ms (kept in order and after time zero).
    pub estop_ms: u64,
}

impl Default for Variation {
    /// ±10 mm, ±20 mrad, ±20 ms: a robot put down by hand, a referee's hand on the button.
    fn default() -> Self {
        Variation {
            start_mm: 10.0,
            heading_mrad: 20.0,
            estop_ms: 20,
        }
    }
}

impl Variation {
    /// `base` as seed `seed` varies it.
    pub fn apply(&self, base: &Scenario, seed: u64) -> Scenario {
        let mut s = base.clone();
        if seed == 0 {
            return s;
        }
        // One stream per seed, decorrelated from the chassis's own noise stream.
        let mut rng = SplitMix64::new(seed ^ 0x5EED_5EED_5EED_5EED);
        if let Some(c) = &mut s.chassis {
            c.x_mm = (f64::from(c.x_mm) + rng.symmetric(self.start_mm)).round() as i16;
            c.y_mm = (f64::from(c.y_mm) + rng.symmetric(self.start_mm)).round() as i16;
            c.theta_mrad =
                (f64::from(c.theta_mrad) + rng.symmetric(self.heading_mrad)).round() as i16;
            c.seed = seed;
        }
        if let Some(p) = &mut s.power {
            let mut floor = 0;
            for change in &mut p.estop {
                let j = rng.symmetric(self.estop_ms as f64).round() as i64;
                change.at_ms = (change.at_ms as i64 + j).max(floor as i64) as u64;
                floor = change.at_ms;
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scenario {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/power-estop.toml");
        Scenario::load(&path).unwrap()
    }

    #[test]
    fn seed_zero_is_the_spec_and_others_stay_within_the_jitter() {
        let b = base();
        let v = Variation::default();
        let same = v.apply(&b, 0);
        assert_eq!(
            same.chassis.as_ref().unwrap().x_mm,
            b.chassis.as_ref().unwrap().x_mm
        );
        let mut moved = 0;
        for seed in 1..50 {
            let s = v.apply(&b, seed);
            let (c, c0) = (s.chassis.as_ref().unwrap(), b.chassis.as_ref().unwrap());
            assert!((c.x_mm - c0.x_mm).abs() <= 10 && (c.y_mm - c0.y_mm).abs() <= 10);
            assert!((c.theta_mrad - c0.theta_mrad).abs() <= 20);
            moved += usize::from(c.x_mm != c0.x_mm);
            let e = &s.power.as_ref().unwrap().estop;
            assert!(e.windows(2).all(|w| w[0].at_ms <= w[1].at_ms), "{e:?}");
            assert!(e[0].at_ms.abs_diff(400) <= 20, "{e:?}");
            // The same seed, the same run.
            assert_eq!(v.apply(&b, seed).power.unwrap().estop, *e);
        }
        assert!(moved > 40, "the seeds vary the start: {moved} of 49");
    }
}
