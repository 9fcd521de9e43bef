#!/usr/bin/env bash
# Quick start, the main job: installs the missing system packages it needs (Embree), trains
# on the embedded default capture (or on the capture and flags given, passed to `train`),
# evaluates the run on its held-out frames and prints where the metrics and figures are.
#
# usage: scripts/train-default.sh [train flags, e.g. --data DIR --out RUN]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-system-packages.sh train
out=""
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  [ "${args[$i]}" = "--out" ] && out="${args[$((i + 1))]:-}"
done
# The run directory must be known to evaluate it, so name the default one explicitly.
[ -z "$out" ] && out=runs/cesiumman && args+=(--out "$out")
# Only what this job runs, on the CPU backend: the first build then skips wgpu and CubeCL and
# the exporters' ONNX and tract crates (README, Quick start, for what each costs). The test
# command builds both backends and every binary, as `cargo build --release --workspace` does.
cargo build --release --workspace --bin train --bin eval --no-default-features --features ndarray
target/release/train "${args[@]}"
target/release/eval --run "$out"
echo "metrics: $out/eval/metrics.json, table: $out/eval/table.md, figures: $out/eval/*.png, losses: $out/losses.png"
