#!/usr/bin/env bash
# Runs every test: the Rust suite (oracle, FFI, header, the C program) and, once the CMake
# build exists, ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/bootstrap.sh
cargo test --locked --all-targets
if [ -f CMakeLists.txt ] && grep -q "enable_testing" CMakeLists.txt; then
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
    cmake --build build -j2
    (cd build && ctest --output-on-failure)
fi
