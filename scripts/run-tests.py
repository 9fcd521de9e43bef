#!/usr/bin/env python3
"""Runs the workspace's tests in an optimised profile (release unless told) with two test binaries at a time.

`cargo test` runs its test binaries one after the other, and most of our long ones train or
render on one core (burn's ndarray backend is built without its thread pool: its products are
small), so the second core idles for most of the suite. This builds every test binary with
`cargo test --no-run`, runs them `--jobs` at a time (the longest first), each in its package's
folder with the environment cargo gives it, prints each one's output whole when it ends, then
runs the doctests. It exits non-zero when any test fails, naming the binaries that failed.

The test binaries get `$VINECS_TEST_PATH` as their PATH when it is set (`scripts/test.sh` sets
it to its own): a Python launcher such as pyenv's puts its interpreter's folder first in the
PATH of this script, and Blender's embedded Python, which the Blender tests start, would then
take that interpreter's standard library instead of the system one (without numpy).

cargo-nextest does the same and more, but building it takes longer on two cores than it saves,
and its prebuilt binaries are not on the package registries.

    scripts/run-tests.py [--jobs N] [--profile NAME] [-- ARGS FOR EVERY TEST BINARY]
"""

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
import threading
import time

# Test binaries that ran longest (about 40 to 140 s each on two cores), started first so that
# the short ones fill the gaps; the rest follow in cargo's order.
LONGEST_FIRST = [
    "smoke",
    "evaluation",
    "recovery",
    "edge_cases",
    "training",
    "template_refinement",
    "gltf",
    "motion_offsets",
    "viewer",
    "prepare",
    "pose_refinement",
]


def test_binaries(profile, cargo_args):
    """(package, target, kind, package folder, executable) of every test binary, built first."""
    command = ["cargo", "test", "--profile", profile, "--workspace", "--no-run", "--message-format=json-render-diagnostics"]
    build = subprocess.run(command + cargo_args, stdout=subprocess.PIPE, text=True)
    if build.returncode != 0:
        sys.exit(f"run-tests: `{' '.join(command)}` failed (exit {build.returncode})")
    binaries = []
    for line in build.stdout.splitlines():
        message = json.loads(line)
        if message.get("reason") != "compiler-artifact" or not message.get("executable"):
            continue
        if not message["profile"]["test"]:
            continue
        package = message["package_id"]
        name = message["target"]["name"]
        kind = message["target"]["kind"][0]
        folder = os.path.dirname(message["manifest_path"])
        binaries.append((package, name, kind, folder, message["executable"]))
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    return sorted(binaries, key=lambda b: rank.get(b[1], len(rank)))


def package_name(package_id):
    """`vinecs-train` from a cargo package id (`path+file:///...#vinecs-train@0.1.0`)."""
    return package_id.rsplit("#", 1)[-1].split("@")[0].split(":")[0]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="test binaries run at once (default 2)")
    parser.add_argument(
        "--profile", default="release", help="cargo profile to build the tests in (default release; the test command's: ci)"
    )
    parser.add_argument("binary_args", nargs="*", help="arguments for every test binary (after --)")
    args = parser.parse_args()
    if args.jobs < 1:
        sys.exit(f"run-tests: --jobs {args.jobs}: expected at least 1")

    binaries = test_binaries(args.profile, [])
    print(f"run-tests: {len(binaries)} test binaries, {args.jobs} at a time", flush=True)
    printing = threading.Lock()
    failed = []

    def run(binary):
        package, name, kind, folder, executable = binary
        env = dict(os.environ, CARGO_MANIFEST_DIR=folder, CARGO_PKG_NAME=package_name(package))
        env["PATH"] = os.environ.get("VINECS_TEST_PATH", os.environ["PATH"])
        with printing:
            print(f"     Started {package_name(package)} {kind} {name}", flush=True)
        started = time.monotonic()
        result = subprocess.run(
            [executable] + args.binary_args, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
        )
        seconds = time.monotonic() - started
        label = f"{package_name(package)} {kind} {name}"
        with printing:
            print(f"\n     Running {label} ({os.path.relpath(executable)}) in {seconds:.1f} s", flush=True)
            sys.stdout.write(result.stdout.decode(errors="replace"))
            sys.stdout.flush()
            if result.returncode != 0:
                failed.append(f"{label} (exit {result.returncode})")

    started = time.monotonic()
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for future in [pool.submit(run, b) for b in binaries]:
            future.result()
    print(f"\nrun-tests: the test binaries took {time.monotonic() - started:.0f} s", flush=True)
    doctests = subprocess.run(["cargo", "test", "--profile", args.profile, "--workspace", "--doc"])
    if doctests.returncode != 0:
        failed.append(f"doctests (exit {doctests.returncode})")
    if failed:
        sys.exit("run-tests: failed: " + ", ".join(failed))
    print("run-tests: every test passed")


if __name__ == "__main__":
    main()
