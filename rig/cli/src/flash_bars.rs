//! Flashing progress as indicatif bars, one per phase (erase, program, verify): `rig flash`, and
//! `rig run --bench` for each board it flashes.
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rig_probe::{FlashProgress, Phase};

/// One indicatif bar per phase.
pub struct Bars {
    multi: MultiProgress,
    bars: Vec<(Phase, ProgressBar)>,
}

impl Bars {
    pub fn new() -> Self {
        Self {
            multi: MultiProgress::new(),
            bars: Vec::new(),
        }
    }

    fn bar(&self, phase: Phase) -> Option<&ProgressBar> {
        self.bars.iter().rfind(|(p, _)| *p == phase).map(|(_, b)| b)
    }
}

impl FlashProgress for Bars {
    fn start(&mut self, phase: Phase, total: Option<u64>) {
        let bar = self.multi.add(ProgressBar::new(total.unwrap_or(0)));
        let style = ProgressStyle::with_template("{msg:>8} [{bar:40}] {bytes}/{total_bytes}")
            .expect("a valid template")
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_message(match phase {
            Phase::Erase => "erase",
            Phase::Program => "program",
            Phase::Verify => "verify",
        });
        self.bars.push((phase, bar));
    }

    fn advance(&mut self, phase: Phase, bytes: u64) {
        if let Some(bar) = self.bar(phase) {
            bar.inc(bytes);
        }
    }

    fn finish(&mut self, phase: Phase) {
        if let Some(bar) = self.bar(phase) {
            bar.finish();
        }
    }
}
