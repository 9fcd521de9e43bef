#!/usr/bin/env bash
# Fuzzes every reader of user files for SECONDS (default 600) per target, not in CI (CI runs
# fuzz/tests/smoke.rs, 20 s per target). Panicking inputs are saved under fuzz-findings/;
# a hang or an allocation over 1 GiB aborts with the input left as
# fuzz-findings/<target>/current (its file named in current.file).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-600}"
cargo build --release --workspace
target/release/fuzz-readers --seconds "$seconds" --findings fuzz-findings
