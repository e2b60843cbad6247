#!/usr/bin/env bash
# Runs every test: the Rust suite (oracle, FFI, header, the C program) and, once the CMake
# build exists, ctest. Ends with one summary line over all test binaries.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/bootstrap.sh

log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo build --locked --examples
cargo test --locked --lib --tests 2>&1 | tee "$log"
if [ -f CMakeLists.txt ] && grep -q "enable_testing" CMakeLists.txt; then
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
    cmake --build build -j2
    (cd build && ctest --output-on-failure) 2>&1 | tee -a "$log"
fi
passed=$(grep -oE '^test result: [A-Za-z]+\. [0-9]+ passed' "$log" | grep -oE '[0-9]+ passed' | awk '{s += $1} END {print s + 0}')
failed=$(grep -oE '^test result: [A-Za-z]+\. [0-9]+ passed; [0-9]+ failed' "$log" | grep -oE '[0-9]+ failed' | awk '{s += $1} END {print s + 0}')
echo "total: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
