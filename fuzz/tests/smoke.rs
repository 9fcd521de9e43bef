//! The CI smoke run of every fuzz target: `VINECS_FUZZ_SECONDS` (default 20) seconds each
//! under the allocation limit and the hang watchdog; no input may make a reader panic.
//!
//! The targets run in [`PROCESSES`] `fuzz-readers` processes side by side, each with every
//! guard of its own (the allocation limit, the watchdog and the panic hook are per process):
//! the same cases as one after the other, in half the wall-clock time on two cores.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};

use vinecs_fuzz::targets::all_targets;

const PROCESSES: usize = 2;

/// The `| target | executions | per second | refused | accepted | panics |` rows of
/// `fuzz-readers`' table: refused and panics per target.
fn table_rows(table: &str) -> BTreeMap<String, (u64, u64)> {
    table
        .lines()
        .filter_map(|line| {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let [_, target, _, _, refused, _, panics, _] = cells[..] else { return None };
            Some((target.to_string(), (refused.parse().ok()?, panics.parse().ok()?)))
        })
        .collect()
}

/// Every finding's message (`findings/<target>/panic-*.txt`).
fn finding_messages(findings: &Path) -> Vec<String> {
    let Ok(targets) = std::fs::read_dir(findings) else { return Vec::new() };
    targets
        .flatten()
        .flat_map(|target| std::fs::read_dir(target.path()).into_iter().flatten().flatten())
        .filter(|file| file.path().extension().is_some_and(|e| e == "txt"))
        .map(|file| format!("{}: {}", file.path().display(), std::fs::read_to_string(file.path()).unwrap_or_default()))
        .collect()
}

#[test]
fn no_reader_panics_on_mutated_seeds() {
    let seconds: f64 = std::env::var("VINECS_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let scratch = tempfile::tempdir().unwrap();
    let findings = scratch.path().join("findings");
    let names: Vec<&str> = all_targets(scratch.path()).iter().map(|t| t.name).collect();
    let children: Vec<_> = (0..PROCESSES)
        .map(|shard| {
            let mut command = Command::new(env!("CARGO_BIN_EXE_fuzz-readers"));
            command.arg("--seconds").arg(seconds.to_string()).arg("--findings").arg(&findings);
            for name in names.iter().skip(shard).step_by(PROCESSES) {
                command.arg("--target").arg(name);
            }
            command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("fuzz-readers starts")
        })
        .collect();
    let mut rows = BTreeMap::new();
    for child in children {
        let output = child.wait_with_output().expect("fuzz-readers runs");
        let stdout = String::from_utf8_lossy(&output.stdout);
        print!("{stdout}");
        assert!(
            output.status.success(),
            "fuzz-readers failed ({}):\n{}\n{}",
            output.status,
            String::from_utf8_lossy(&output.stderr),
            finding_messages(&findings).join("\n")
        );
        rows.extend(table_rows(&stdout));
    }
    for name in &names {
        let Some(&(refused, panics)) = rows.get(*name) else { panic!("{name}: no row in fuzz-readers' table") };
        assert!(refused > 0, "{name}: no mutation was refused; the target does not reach its reader");
        assert_eq!(panics, 0, "{name}: {}", finding_messages(&findings).join("\n"));
    }
}

#[test]
fn the_table_rows_are_read_back() {
    let table = "| target | executions | per second | refused | accepted | panics |\n|---|---:|---:|---:|---:|---:|\n\
                 | obj | 120 | 6 | 100 | 20 | 0 |\n| glb | 9 | 1 | 0 | 8 | 1 |\n";
    let rows = table_rows(table);
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert_eq!(rows["obj"], (100, 0));
    assert_eq!(rows["glb"], (0, 1));
}
