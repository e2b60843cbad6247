#!/usr/bin/env bash
# Builds everything (the Rust library through cargo, the Embree host through CMake) and renders
# the default scene, the Cornell Box, to build/cornell_box.png (and its linear build/cornell_box.pfm).
# Extra arguments go to bpm-render, e.g. `--phases 256` or `--store kd-tree`.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/bootstrap.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
build/cpp_host/bpm-render cpp_host/scenes/cornell_box.obj -o build/cornell_box.png "$@"
echo "wrote build/cornell_box.png and build/cornell_box.pfm"
