#!/usr/bin/env bash
# The "Real captures" benchmark of the README: one generated capture of CesiumMan (random
# motion, dual quaternion ground truth, 12 views, 256 px, 160 / 60 frames) and copies of it
# with tracker-like errors on the training frames (`perturb`): 3 degrees per axis and 1 cm at
# the root, 1 degree and 5 mm, and masks eroded or dilated by up to 2 px. Each is trained with
# the shipped defaults, without and with `--refine-poses`, and evaluated on the exact test
# frames (eval also reports the training poses' errors against the truth). Tables go to
# OUT/<capture>-<mode>/eval/table.md and OUT/benchmark.md.
#
# usage: scripts/pose-noise-benchmark.sh [OUT] [CAPTURE ...]    (OUT defaults to runs/pose-noise;
#        captures: exact, pose3, pose1, masks2)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/pose-noise}"
shift $(( $# > 0 ? 1 : 0 )) || true
captures=("$@")
[ ${#captures[@]} -eq 0 ] && captures=(exact pose3 pose1 masks2)
cargo build --release --workspace --bins
mkdir -p "$out/captures"
exact="$out/captures/exact"
if [ ! -f "$exact/subject.json" ]; then
  rm -rf "$exact"
  target/release/make-dataset --out "$exact" --motion random --deform dqs --views 12 --res 256 \
    --train-frames 160 --test-frames 60
fi
generate() { # name
  local dir="$out/captures/$1"
  [ "$1" = exact ] || [ -f "$dir/perturbation.json" ] && return
  rm -rf "$dir"
  case "$1" in
    pose3) target/release/perturb --data "$exact" --out "$dir" --pose-noise 3 --root-noise 0.01 ;;
    pose1) target/release/perturb --data "$exact" --out "$dir" --pose-noise 1 --root-noise 0.005 ;;
    masks2) target/release/perturb --data "$exact" --out "$dir" --mask-noise 2 ;;
    *) echo "unknown capture $1 (exact, pose3, pose1, masks2)" >&2; exit 2 ;;
  esac
}
train() { # capture, run name, flags...
  local data="$out/captures/$1" run="$out/$2"; shift 2
  if [ -f "$run/train_summary.json" ]; then
    echo "$run: already trained"
  elif [ -d "$run" ]; then
    target/release/train --data "$data" --out "$run" --resume "$@"
  else
    target/release/train --data "$data" --out "$run" "$@"
  fi
  target/release/eval --run "$run" --no-resolutions --weights "$exact/template/weights.npy"
}
: > "$out/benchmark.md"
for capture in "${captures[@]}"; do
  generate "$capture"
  train "$capture" "$capture-tracked"
  train "$capture" "$capture-refined" --refine-poses
  for mode in tracked refined; do
    { echo "## $capture, $mode poses"; echo; cat "$out/$capture-$mode/eval/table.md"; echo; } >> "$out/benchmark.md"
  done
done
echo "tables: $out/benchmark.md"
