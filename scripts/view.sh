#!/usr/bin/env bash
# Serves the viewer (viewer/index.html, three.js from npm) with a GLB written by
# `export --format gltf` and prints the URL to open.
#
# usage: scripts/view.sh FILE.glb [PORT]        (PORT defaults to 8000)
set -euo pipefail
cd "$(dirname "$0")/.."
file="${1:?usage: scripts/view.sh FILE.glb [PORT]}"
port="${2:-8000}"
[ -f "$file" ] || { echo "$file: no such file" >&2; exit 1; }
[ -d viewer/node_modules/three ] || npm ci --prefix viewer --no-audit --no-fund --silent
mkdir -p viewer/data
name="$(basename "$file")"
cp "$file" "viewer/data/$name"
echo "open http://127.0.0.1:$port/index.html?file=data/$name   (Ctrl-C stops the server)"
exec python3 -m http.server "$port" --bind 127.0.0.1 --directory viewer
