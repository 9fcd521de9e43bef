#!/usr/bin/env bash
# The test command: installs what the tests need (system packages, trimesh, onnx and
# onnxruntime in a virtual environment for the cross-checks, the glTF validator and three.js
# from npm), then runs the whole suite in the release profile and the bad-input probes of every
# command. `.ci/run` calls exactly this.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-system-packages.sh
# wgpu's Vulkan loader warns on every device start without a runtime directory.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
if [ ! -x target/cross-check-venv/bin/python ]; then
  python3 -m venv target/cross-check-venv
fi
target/cross-check-venv/bin/pip install -q -r scripts/requirements-cross-check.txt
export VINECS_PYTHON="$PWD/target/cross-check-venv/bin/python"
# The Khronos glTF validator (npm, pinned by scripts/gltf-validator/package-lock.json).
npm ci --prefix scripts/gltf-validator --no-audit --no-fund --silent
# three.js for the viewer (pinned by viewer/package-lock.json), shown in headless Chromium.
npm ci --prefix viewer --no-audit --no-fund --silent
for component in fmt clippy; do
  if ! cargo "$component" --version > /dev/null 2>&1; then
    echo "cargo $component is missing: rustup component add ${component/fmt/rustfmt}" >&2
    exit 1
  fi
done
# Formatting (rustfmt.toml) and lints fail before the long build.
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
# Each backend alone must build, warnings-free: type-checked (with the lints) only, since a
# second release build of burn would double the time of this script.
for backend in ndarray wgpu; do
  echo "cargo clippy: $backend alone"
  cargo clippy --workspace --all-targets --quiet --no-default-features --features "$backend" -- -D warnings
done
# Every test binary in the release profile, two at a time (`cargo test --release --workspace`
# runs the same one at a time; the long ones use one core): scripts/run-tests.py.
VINECS_TEST_PATH="$PATH" python3 scripts/run-tests.py
# Bad input through every command: the probes (about a minute; README, "Tests").
cargo build --release --workspace --bins --quiet
python3 scripts/probe_bad_input.py --out target/probe-report
