#!/usr/bin/env bash
# Quick start: installs missing system packages, then trains on the embedded default capture.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-system-packages.sh
exec cargo run --release --bin train -- "$@"
