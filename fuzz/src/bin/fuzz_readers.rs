//! `fuzz-readers`: mutates seed files of every reader of user files and reports executions,
//! rates and findings (panics saved under `--findings`; hangs and allocations over 1 GiB
//! abort with the input left as `<findings>/<target>/current`).
//!
//! cargo run --release --bin fuzz-readers -- --seconds 600 --findings fuzz-findings

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_fuzz::guard::{GuardedAllocator, start_watchdog};
use vinecs_fuzz::targets::all_targets;
use vinecs_fuzz::{fuzz, table};

#[global_allocator]
static ALLOCATOR: GuardedAllocator = GuardedAllocator;

#[derive(Parser)]
#[command(about = "Fuzz the readers of user files (stable toolchain, seed-based mutation)")]
struct Args {
    /// Run only this target (obj, ply, capture, export, reconstruct-options, exr, config,
    /// skeletool, gltf, glb, burnpack, run, weights); repeat it for several.
    #[arg(long)]
    target: Vec<String>,
    /// Seconds per target.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Where panicking inputs are saved.
    #[arg(long, default_value = "fuzz-findings")]
    findings: PathBuf,
    /// Seed of the mutation sequence (the same seed replays the same cases).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.seconds > 0.0 && args.seconds.is_finite()) {
        eprintln!("error: --seconds must be a positive number, got {}", args.seconds);
        return ExitCode::FAILURE;
    }
    let clock = start_watchdog();
    let scratch = match tempfile::tempdir() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: no temporary folder: {e}");
            return ExitCode::FAILURE;
        }
    };
    let targets = all_targets(scratch.path());
    let names: Vec<&str> = targets.iter().map(|t| t.name).collect();
    if let Some(t) = args.target.iter().find(|t| !names.contains(&t.as_str())) {
        eprintln!("error: --target {t}: expected one of {}", names.join(", "));
        return ExitCode::FAILURE;
    }
    let mut reports = Vec::new();
    for target in targets.iter().filter(|t| args.target.is_empty() || args.target.iter().any(|n| n == t.name)) {
        eprintln!("fuzzing {} for {} s", target.name, args.seconds);
        match fuzz(target, args.seconds, args.seed, &args.findings, clock) {
            Ok(report) => {
                // Each target's numbers as soon as it is done: an abort in a later target (a
                // hang, an allocation over the limit) does not lose them.
                eprintln!(
                    "{}: {} executions ({:.0}/s), {} refused, {} accepted, {} panics",
                    report.target,
                    report.executions,
                    report.per_second(),
                    report.refused,
                    report.accepted,
                    report.panics.len()
                );
                reports.push(report);
            }
            Err(e) => {
                eprintln!("error: {}: {e}", target.name);
                return ExitCode::FAILURE;
            }
        }
    }
    print!("{}", table(&reports));
    let panics: Vec<_> = reports.iter().flat_map(|r| &r.panics).collect();
    if panics.is_empty() {
        ExitCode::SUCCESS
    } else {
        for p in &panics {
            eprintln!("finding: {} (message beside it, .txt)", p.display());
        }
        ExitCode::FAILURE
    }
}
