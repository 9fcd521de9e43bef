#!/usr/bin/env bash
# Quick start, the main job: installs missing system packages, trains on the embedded default
# capture (or on the capture and flags given, passed to `train`), evaluates the run on its
# held-out frames and prints where the metrics and figures are.
#
# usage: scripts/train-default.sh [train flags, e.g. --data DIR --out RUN]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-system-packages.sh
out=""
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  [ "${args[$i]}" = "--out" ] && out="${args[$((i + 1))]:-}"
done
# The run directory must be known to evaluate it, so name the default one explicitly.
[ -z "$out" ] && out=runs/cesiumman && args+=(--out "$out")
cargo build --release --workspace --bins
target/release/train "${args[@]}"
target/release/eval --run "$out"
echo "metrics: $out/eval/metrics.json, table: $out/eval/table.md, figures: $out/eval/*.png, losses: $out/losses.png"
