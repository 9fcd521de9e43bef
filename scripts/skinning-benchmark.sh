#!/usr/bin/env bash
# The skinning benchmark of the README on three generated captures of CesiumMan:
#   default  the default capture's settings (clip motion, LBS ground truth, 8 views, 256 px),
#            with ground truth for the training frames too (for scan supervision);
#   dqs-512  random motion, dual quaternion ground truth, 12 views, 512 px, 160 / 60 frames;
#   dqs-256  the same at 256 px and 8 views.
# Per capture it trains the full method, static weights, the full method without the rendering
# loss (no-rend) and the full method from scans, and
# evaluates them with the initial weights and LBS with the character's own weights
# (template/weights.npy) as reference rows. Tables go to OUT/<capture>/table.md and
# OUT/benchmark.md.
#
# usage: scripts/skinning-benchmark.sh [OUT] [CAPTURE ...]     (OUT defaults to runs/benchmark)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/benchmark}"
shift $(( $# > 0 ? 1 : 0 )) || true
captures=("$@")
[ ${#captures[@]} -eq 0 ] && captures=(default dqs-512 dqs-256)
cargo build --release --workspace --bins
mkdir -p "$out/captures"
generate() { # name
  local dir="$out/captures/$1"
  [ -f "$dir/subject.json" ] && return
  rm -rf "$dir"
  case "$1" in
    default) target/release/make-dataset --out "$dir" --gt-frames all ;;
    dqs-512) target/release/make-dataset --out "$dir" --motion random --deform dqs --views 12 --res 512 --train-frames 160 --test-frames 60 --gt-frames all ;;
    dqs-256) target/release/make-dataset --out "$dir" --motion random --deform dqs --views 8 --res 256 --train-frames 160 --test-frames 60 --gt-frames all ;;
    *) echo "unknown capture $1 (default, dqs-512, dqs-256)" >&2; exit 2 ;;
  esac
}
train() { # capture, name, flags...
  local data="$out/captures/$1" run="$out/$1/$2"; shift 2
  if [ -f "$run/train_summary.json" ]; then
    echo "$run: already trained"
  elif [ -d "$run" ]; then
    target/release/train --data "$data" --out "$run" --resume "$@"
  else
    target/release/train --data "$data" --out "$run" "$@"
  fi
}
: > "$out/benchmark.md"
for capture in "${captures[@]}"; do
  generate "$capture"
  train "$capture" ours
  train "$capture" static --ablation static
  train "$capture" no-rend --ablation no-rend
  train "$capture" scans --supervision scans
  target/release/eval --run "$out/$capture/ours" --no-resolutions --compare "$out/$capture/static" "$out/$capture/no-rend" "$out/$capture/scans" \
    --weights "$out/captures/$capture/template/weights.npy"
  cp "$out/$capture/ours/eval/table.md" "$out/$capture/table.md"
  { echo "## $capture"; echo; cat "$out/$capture/table.md"; echo; } >> "$out/benchmark.md"
done
echo "tables: $out/benchmark.md"
