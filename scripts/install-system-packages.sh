#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages the build and the tests need, if they are missing:
# Embree 3 (ray casting), Mesa's lavapipe Vulkan driver and the Vulkan loader (wgpu backend
# on machines without a GPU), pkg-config, Python 3 with venv (trimesh and onnxruntime
# cross-checks), Node.js with npm (the Khronos glTF validator of the GLB tests, three.js of
# the viewer), Chromium (the viewer's headless test) and Blender with numpy (the GLB import test and the Blender capture generator).
#
# usage: scripts/install-system-packages.sh [train]
#   train: only what building and running `train` and `eval` on the CPU backend needs (Embree and
#   pkg-config), for the Quick start's first command; without it, everything the tests need.
set -euo pipefail
if [ "${1:-}" = "train" ]; then
  packages=(libembree-dev pkg-config)
elif [ -z "${1:-}" ]; then
  packages=(libembree-dev mesa-vulkan-drivers libvulkan1 pkg-config python3 python3-venv chromium blender python3-numpy ffmpeg)
else
  echo "install-system-packages.sh: unknown package set '$1' (expected 'train' or nothing)" >&2
  exit 2
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Node.js may come from elsewhere than Debian (NodeSource's nodejs bundles npm): the commands count.
if [ -z "${1:-}" ] && { ! command -v node > /dev/null || ! command -v npm > /dev/null; }; then
  missing+=(nodejs npm)
fi
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "installing: ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
