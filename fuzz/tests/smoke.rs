//! The CI smoke run of every fuzz target: `VINECS_FUZZ_SECONDS` (default 20) seconds each
//! under the allocation limit and the hang watchdog; no input may make a reader panic.

use vinecs_fuzz::guard::{GuardedAllocator, start_watchdog};
use vinecs_fuzz::targets::all_targets;
use vinecs_fuzz::{fuzz, table};

#[global_allocator]
static ALLOCATOR: GuardedAllocator = GuardedAllocator;

#[test]
fn no_reader_panics_on_mutated_seeds() {
    let seconds: f64 = std::env::var("VINECS_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let clock = start_watchdog();
    let scratch = tempfile::tempdir().unwrap();
    let findings = scratch.path().join("findings");
    let targets = all_targets(scratch.path());
    let reports: Vec<_> = targets.iter().map(|t| fuzz(t, seconds, 1, &findings, clock).unwrap()).collect();
    println!("{}", table(&reports));
    for r in &reports {
        assert!(r.refused > 0, "{}: no mutation was refused; the target does not reach its reader", r.target);
    }
    let panics: Vec<String> = reports
        .iter()
        .flat_map(|r| &r.panics)
        .map(|p| format!("{}: {}", p.display(), std::fs::read_to_string(p.with_extension("txt")).unwrap_or_default()))
        .collect();
    assert!(panics.is_empty(), "inputs that made a reader panic:\n{}", panics.join("\n"));
}
