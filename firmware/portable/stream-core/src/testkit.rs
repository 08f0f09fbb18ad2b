//! Dev-only helpers shared by the codecs' tests, corpus replays and benches (feature
//! `testkit`, which needs `std`; the codecs enable it in `[dev-dependencies]` only).

use std::format;
use std::path::{Path, PathBuf};
use std::string::String;
use std::vec::Vec;

/// `A5 51 FF` — bytes as upper-case hex pairs separated by spaces (golden files, messages).
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&format!("{b:02X}"));
    }
    s
}

/// A crate's `cargo fuzz` directory: seed corpora per fuzz target in `corpus/<target>/`,
/// minimised crashes in `regressions/`.
#[derive(Debug, Clone)]
pub struct FuzzDir {
    root: PathBuf,
}

/// The command that regenerates the seed corpora (the codecs' `write_*_corpus` examples).
pub const REGENERATE_CORPUS: &str = "just corpus";

impl FuzzDir {
    /// The `fuzz/` directory of the crate at `manifest_dir` (pass `env!("CARGO_MANIFEST_DIR")`).
    pub fn of_crate(manifest_dir: &str) -> FuzzDir {
        FuzzDir {
            root: Path::new(manifest_dir).join("fuzz"),
        }
    }

    /// The directory itself.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// Writes `seeds` as `corpus/<target>/<name>`, each file only if it differs (other files,
    /// such as minimised inputs found by the fuzzer, stay). For the generators, not the tests.
    /// Returns (seeds, files written).
    pub fn write_seeds<N: AsRef<str>>(
        &self,
        target: &str,
        seeds: impl IntoIterator<Item = (N, Vec<u8>)>,
    ) -> (usize, usize) {
        let dir = self.root.join("corpus").join(target);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        let (mut n, mut written) = (0, 0);
        for (name, bytes) in seeds {
            n += 1;
            if self.seed_is_current(target, name.as_ref(), &bytes) {
                continue;
            }
            let path = dir.join(name.as_ref());
            std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            written += 1;
        }
        (n, written)
    }

    /// `true` if `corpus/<target>/<name>` holds exactly `bytes` (the committed seeds are
    /// what the generator writes today).
    pub fn seed_is_current(&self, target: &str, name: &str, bytes: &[u8]) -> bool {
        std::fs::read(self.root.join("corpus").join(target).join(name)).is_ok_and(|b| b == bytes)
    }

    /// Panics, naming every missing or different file and [`REGENERATE_CORPUS`], unless each
    /// of `seeds` is committed as `corpus/<target>/<name>` byte for byte.
    #[track_caller]
    pub fn assert_seeds_current<N: AsRef<str>>(
        &self,
        target: &str,
        seeds: impl IntoIterator<Item = (N, Vec<u8>)>,
    ) {
        let stale: Vec<String> = seeds
            .into_iter()
            .filter(|(name, bytes)| !self.seed_is_current(target, name.as_ref(), bytes))
            .map(|(name, _)| format!("corpus/{target}/{}", name.as_ref()))
            .collect();
        assert!(
            stale.is_empty(),
            "{} seed(s) under {} are missing or not what the generator writes: {}; \
             regenerate them with `{REGENERATE_CORPUS}` and review the diff",
            stale.len(),
            self.root.display(),
            stale.join(", ")
        );
    }

    /// Calls `check` on every file of `corpus/<target>/` for each target, then of
    /// `regressions/`; returns how many files it replayed and panics if there were none.
    pub fn replay(&self, targets: &[&str], mut check: impl FnMut(&Path, &[u8])) -> usize {
        let mut dirs: Vec<PathBuf> = targets
            .iter()
            .map(|t| self.root.join("corpus").join(t))
            .collect();
        dirs.push(self.root.join("regressions"));
        let mut n = 0;
        for dir in dirs {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            let mut paths: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file())
                .collect();
            paths.sort();
            for path in paths {
                let bytes =
                    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                check(&path, &bytes);
                n += 1;
            }
        }
        assert!(
            n > 0,
            "no corpus files under {}; regenerate the seeds with `{REGENERATE_CORPUS}`",
            self.root.display()
        );
        n
    }
}

/// How [`mixed_stream`] interleaves garbage between frames.
#[derive(Debug, Clone, Copy)]
pub struct Mix {
    /// Frames in the stream (cycling through the given ones).
    pub frames: usize,
    /// Seed of the garbage generator (a 32-bit LCG).
    pub seed: u32,
    /// Garbage bytes after frame `i`.
    pub garbage: fn(usize) -> usize,
    /// If set, garbage bytes below 16 are replaced by this byte (sync-like noise).
    pub sync_like: Option<u8>,
}

/// The benchmark input: `mix.frames` frames (cycling through `frames`), each followed by
/// pseudo-random garbage.
pub fn mixed_stream(frames: &[Vec<u8>], mix: Mix) -> Vec<u8> {
    let mut out = Vec::new();
    let mut seed = mix.seed;
    if frames.is_empty() {
        return out;
    }
    for i in 0..mix.frames {
        out.extend_from_slice(&frames[i % frames.len()]);
        for _ in 0..(mix.garbage)(i) {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let b = (seed >> 16) as u8;
            out.push(match mix.sync_like {
                Some(s) if b < 16 => s,
                _ => b,
            });
        }
    }
    out
}

/// Benchmarks a byte-at-a-time decoder over `$data` in a criterion group: one fresh decoder
/// per iteration, `push` every byte and `poll` after each one (the most a caller does), and
/// count the good events. The decoder only needs `push`/`poll` returning
/// `Option<Result<_, _>>`.
///
/// ```ignore
/// stream_core::bench_push!(group, "raw_decoder_push", &data, FrameDecoder::new());
/// ```
#[macro_export]
macro_rules! bench_push {
    ($group:expr, $name:expr, $data:expr, $new:expr) => {{
        let data: &[u8] = $data;
        $group.bench_function($name, |b| {
            b.iter(|| {
                let mut d = $new;
                let mut ok = 0usize;
                for &byte in ::core::hint::black_box(data) {
                    if let Some(Ok(_)) = d.push(byte) {
                        ok += 1;
                    }
                    while let Some(r) = d.poll() {
                        ok += r.is_ok() as usize;
                    }
                }
                ::core::hint::black_box(ok)
            })
        });
    }};
}
