#!/usr/bin/env bash
# Installs every dependency of danceformer from Debian's packages.
# Idempotent: quiet and fast when nothing is missing. Run as root (or with sudo available).
set -euo pipefail

# Build toolchain and libraries.
PKGS_BUILD=(build-essential cmake ninja-build ccache pkg-config clang
  libtorch-dev libopenblas0-openmp
  libsndfile1-dev libsamplerate0-dev libsoxr-dev
  libavformat-dev libavcodec-dev libswresample-dev libavutil-dev nlohmann-json3-dev libtinygltf-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libgloo-dev zlib1g-dev
  pybind11-dev python3-pybind11 python3-dev python3-numpy)
# Tools the tests use as real clients / references.
PKGS_TEST=(ffmpeg python3 python3-numpy python3-scipy python3-pytest aubio-tools blender xvfb chromium bc time)

want=("${PKGS_BUILD[@]}")
if [[ "${DANCEFORMER_SETUP_MINIMAL:-0}" != 1 ]]; then
  want+=("${PKGS_TEST[@]}")
  # Node.js may come from another Debian-format repository that bundles npm; only ask for
  # Debian's packages when no node/npm is on the PATH.
  command -v node >/dev/null || want+=(nodejs)
  command -v npm >/dev/null || want+=(npm)
fi

missing=()
for p in "${want[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi

if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# LibTorch falls back to the reference BLAS (about 45x slower) unless the alternatives
# point at OpenBLAS (the OpenMP variant; the pthread one oversubscribes against torch).
arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
for lib in libblas.so.3 liblapack.so.3; do
  target="/usr/lib/$arch/openblas-openmp/$lib"
  if [[ -e "$target" ]]; then
    cur=$(update-alternatives --query "$lib-$arch" 2>/dev/null | awk '/^Value:/{print $2}')
    if [[ "$cur" != "$target" ]]; then
      $SUDO update-alternatives --set "$lib-$arch" "$target" >/dev/null
    fi
  fi
done

# The Khronos glTF validator (npm), installed into the project's tools/node_modules.
if [[ "${DANCEFORMER_SETUP_MINIMAL:-0}" != 1 ]]; then
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
  if [[ ! -e "$root/tools/validator/node_modules/gltf-validator/package.json" ]]; then
    echo "setup: installing gltf-validator (npm)" >&2
    (cd "$root/tools/validator" && npm ci --silent --no-audit --no-fund >/dev/null)
  fi
  # three.js for the headless-Chromium import check of the generated .glb (tools/threejs).
  if [[ -e "$root/tools/threejs/package-lock.json" && ! -e "$root/tools/threejs/node_modules/three/package.json" ]]; then
    echo "setup: installing three.js (npm)" >&2
    (cd "$root/tools/threejs" && npm ci --silent --no-audit --no-fund >/dev/null)
  fi
fi
exit 0
