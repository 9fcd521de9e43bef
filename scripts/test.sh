#!/usr/bin/env bash
# The test command: installs what the tests need (system packages, trimesh, onnx and
# onnxruntime in a virtual environment for the cross-checks, the glTF validator and three.js
# from npm), then runs the whole suite in the `ci` profile (release, with what the tests hardly
# run optimised less) and the bad-input probes of every command. `.ci/run` calls exactly this.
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
# The test build runs clippy's driver (below).
if ! command -v clippy-driver > /dev/null; then
  echo "clippy-driver is not on the PATH (rustup puts it beside cargo with the clippy component)" >&2
  exit 1
fi
# Formatting (rustfmt.toml) fails before anything is built.
cargo fmt --all -- --check
# Each backend alone must build, warnings-free: type-checked and linted only (benchmarks
# included), since a second release build of burn would double the time of this script.
for backend in ndarray wgpu; do
  echo "cargo clippy: $backend alone"
  cargo clippy --workspace --all-targets --quiet --no-default-features --features "$backend" -- -D warnings
done
# The lints of the full build (both backends) come with the build the tests need: clippy's
# driver compiles the workspace's own crates, as `cargo clippy -- -D warnings` has it do (that
# command passes its arguments in CLIPPY_ARGS, joined by `__CLIPPY_HACKERY__`), so that no check
# pass of its own checks every dependency a second time (258 s on two cores, of which the
# one-backend passes above now take 158). Every command below builds with it, so that none
# rebuilds the workspace's crates without it.
export RUSTC_WORKSPACE_WRAPPER=clippy-driver
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
# Every test binary in the `ci` profile (Cargo.toml: the release profile with the dependencies
# that the tests hardly run optimised less), two at a time (`cargo test --release --workspace`
# runs the same one at a time; the long ones use one core): scripts/run-tests.py.
VINECS_TEST_PATH="$PATH" python3 scripts/run-tests.py --profile ci
# Bad input through every command: the probes (about a minute; README, "Tests").
cargo build --profile ci --workspace --bins --quiet
python3 scripts/probe_bad_input.py --bin target/ci --out target/probe-report
