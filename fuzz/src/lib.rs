//! Fuzzing of the readers of user files on a stable toolchain: seed files mutated by
//! [`mutate`], each case run under a panic catcher, an allocation limit and a hang watchdog
//! ([`guard`]). cargo-fuzz needs a nightly compiler, which the machines this project is
//! built on do not have; this driver is the stable alternative.
//!
//! `cargo run --release --bin fuzz-readers -- [--target NAME] [--seconds S]` runs the
//! targets of [`targets::all_targets`]; `fuzz/tests/smoke.rs` runs each for a few seconds in
//! CI; `scripts/fuzz.sh` runs each for 10 minutes.

pub mod guard;
pub mod mutate;
pub mod targets;

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use targets::Target;

#[derive(Debug, Default)]
pub struct Report {
    pub target: String,
    pub executions: u64,
    pub seconds: f64,
    /// Cases the reader refused with an error (the expected outcome).
    pub refused: u64,
    /// Cases the reader accepted.
    pub accepted: u64,
    /// Inputs that made the reader panic, saved under the findings folder.
    pub panics: Vec<PathBuf>,
}

impl Report {
    pub fn per_second(&self) -> f64 {
        self.executions as f64 / self.seconds.max(1e-9)
    }
}

static PANIC_MESSAGE: Mutex<String> = Mutex::new(String::new());

/// Runs `target` for `seconds` (at least one case per seed file) from `rng_seed`; findings go
/// to `findings/<target>/`.
pub fn fuzz(target: &Target, seconds: f64, rng_seed: u64, findings: &Path, clock: Instant) -> anyhow::Result<Report> {
    let work = tempfile::tempdir()?;
    if let Some(base) = &target.base {
        copy_dir(base, work.path())?;
    }
    for (file, bytes) in &target.files {
        let path = work.path().join(file);
        std::fs::create_dir_all(path.parent().expect("a file has a folder"))?;
        std::fs::write(&path, bytes)?;
    }
    // Seeds the reader refuses would only reach its first error paths.
    (target.read)(work.path())
        .map_err(|e| anyhow::anyhow!("{}: the unmutated seed files are refused: {e}", target.name))?;
    let found = findings.join(target.name);
    std::fs::create_dir_all(&found)?;
    let current = found.join("current");
    let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
    let mut report = Report { target: target.name.to_string(), ..Report::default() };
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        *PANIC_MESSAGE.lock().unwrap_or_else(|e| e.into_inner()) = info.to_string();
    }));
    let started = Instant::now();
    while report.executions < target.files.len() as u64 || started.elapsed().as_secs_f64() < seconds {
        let which = rng.random_range(0..target.files.len());
        let (file, seed) = &target.files[which];
        let input = mutate::mutate(seed, &mut rng);
        std::fs::write(&current, &input)?;
        std::fs::write(found.join("current.file"), file.to_string_lossy().as_bytes())?;
        std::fs::write(work.path().join(file), &input)?;
        guard::case_started(clock);
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| (target.read)(work.path())));
        guard::case_finished();
        match outcome {
            Ok(Ok(())) => report.accepted += 1,
            Ok(Err(_)) => report.refused += 1,
            Err(_) => {
                let name = file.file_name().expect("a file name").to_string_lossy().to_string();
                let saved = found.join(format!("panic-{}-{name}", report.panics.len()));
                std::fs::write(&saved, &input)?;
                let message = PANIC_MESSAGE.lock().unwrap_or_else(|e| e.into_inner()).clone();
                std::fs::write(saved.with_extension("txt"), format!("{file:?}: {message}\n"))?;
                report.panics.push(saved);
            }
        }
        std::fs::write(work.path().join(file), seed)?;
        report.executions += 1;
    }
    std::panic::set_hook(previous_hook);
    std::fs::remove_file(&current)?;
    std::fs::remove_file(found.join("current.file"))?;
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}

/// One line per target: executions, rate, refused, accepted, findings.
pub fn table(reports: &[Report]) -> String {
    let mut out = String::from(
        "| target | executions | per second | refused | accepted | panics |\n|---|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        out += &format!(
            "| {} | {} | {:.0} | {} | {} | {} |\n",
            r.target,
            r.executions,
            r.per_second(),
            r.refused,
            r.accepted,
            r.panics.len()
        );
    }
    out
}
