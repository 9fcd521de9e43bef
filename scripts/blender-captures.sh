#!/usr/bin/env bash
# Renders the Blender benchmark captures (scripts/blender/README.md) into a cache folder,
# skipping the ones already complete, timing each and checking each with check_capture.py.
#
# usage: scripts/blender-captures.sh [CACHE]          (default CACHE: target/blender-captures)
# environment:
#   BLENDER=blender        the Blender 3.4+ binary
#   BLENDER_THREADS=1      Cycles render threads (-t); the estimates below assume 1
#   ONLY="skirt ..."       render only these captures
#   QUICK=1                the same captures in --quick form (2 views, 64 px, 4 frames), into CACHE/quick
#   PYTHON=python3         a Python with numpy for check_capture.py (else /usr/bin/python3)
#
# A capture is complete when its generator.json exists (make_capture.py writes it last); a folder
# without it is an interrupted render and is rendered again from scratch. Logs: CACHE/<name>.log,
# check results: CACHE/<name>.check.txt.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cache=${1:-$root/target/blender-captures}
blender=${BLENDER:-blender}
threads=${BLENDER_THREADS:-1}
quick=${QUICK:-0}
script=$root/scripts/blender/make_capture.py
checker=$root/scripts/blender/check_capture.py
cesium=$root/datasets/assets/CesiumMan.gltf
python=${PYTHON:-python3}
if ! "$python" -c "import numpy" 2>/dev/null; then
    python=/usr/bin/python3
fi
if [[ $quick == 1 ]]; then
    cache=$cache/quick
fi
mkdir -p "$cache"

# Seconds per rendered image with one thread, measured on the 2-core development machine
# (scripts/blender/README.md): 256 px at 32 samples; cloth simulation seconds per frame.
seconds_per_image_256=1.05
cloth_seconds_per_frame=2.1

if ! command -v "$blender" >/dev/null; then
    echo "error: '$blender' not found; install Blender 3.4+ or set BLENDER" >&2
    exit 2
fi

# name | make_capture.py options (views, res and frames are parsed back for the estimate)
captures=(
    "cesiumman-twist|--character $cesium --skinning preserve-volume --motion random --twists --views 12 --res 256 --train-frames 160 --test-frames 60 --seed 1"
    "skirt|--character $cesium --garment skirt --skinning lbs --motion random --views 12 --res 256 --train-frames 160 --test-frames 60 --seed 2"
    "procedural-lbs|--character procedural --skinning lbs --motion random --views 12 --res 256 --train-frames 160 --test-frames 60 --seed 3"
)

option() {  # option NAME OPTIONS...: the value after --NAME
    local name=$1
    shift
    while [[ $# -gt 0 ]]; do
        if [[ $1 == "--$name" ]]; then
            echo "$2"
            return
        fi
        shift
    done
}

failed=0
for entry in "${captures[@]}"; do
    name=${entry%%|*}
    read -r -a options <<<"${entry#*|}"
    if [[ -n ${ONLY:-} && " $ONLY " != *" $name "* ]]; then
        continue
    fi
    dir=$cache/$name
    if [[ -f $dir/generator.json ]]; then
        echo "$name: complete in $dir, skipped"
        continue
    fi
    rm -rf "$dir"
    if [[ $quick == 1 ]]; then
        options+=(--quick)
        echo "$name: quick capture"
    else
        views=$(option views "${options[@]}")
        res=$(option res "${options[@]}")
        frames=$(($(option train-frames "${options[@]}") + $(option test-frames "${options[@]}")))
        estimate=$(awk -v v="$views" -v f="$frames" -v r="$res" -v s="$seconds_per_image_256" -v t="$threads" \
            -v c="$cloth_seconds_per_frame" -v cloth="$([[ " ${options[*]} " == *" --garment skirt "* ]] && echo 1 || echo 0)" \
            'BEGIN { secs = v * f * s * (r / 256) ^ 2 / t + cloth * (f + 24); printf "%.1f h", secs / 3600 }')
        echo "$name: $((views * frames)) images of ${res} px; estimated $estimate with $threads thread(s)"
    fi
    start=$(date +%s)
    if ! "$blender" -b --factory-startup -t "$threads" --python "$script" -- --out "$dir" "${options[@]}" \
        >"$cache/$name.log" 2>&1 || [[ ! -f $dir/generator.json ]]; then
        echo "$name: FAILED after $(($(date +%s) - start)) s; last lines of $cache/$name.log:" >&2
        tail -n 5 "$cache/$name.log" >&2
        failed=1
        continue
    fi
    echo "$name: rendered in $(($(date +%s) - start)) s"
    # Volume-preserving skinning departs from LBS on purpose: report its deviation, do not fail on it.
    check=()
    if [[ " ${options[*]} " == *" preserve-volume "* ]]; then
        check=(--report-only)
    fi
    if "$python" "$checker" "$dir" "${check[@]}" --frames-step 5 >"$cache/$name.check.txt" 2>&1; then
        echo "$name: $(grep -E '^skinning: [0-9]+ frames' "$cache/$name.check.txt")"
    else
        echo "$name: check FAILED, see $cache/$name.check.txt" >&2
        failed=1
    fi
done
exit $failed
