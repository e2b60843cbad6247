#!/usr/bin/env bash
# Runs every test: the Rust suite (`cargo test`: oracle, FFI, header, C programs, renderer)
# and the CMake build's `ctest` (C/C++ API programs plain and under sanitizers, the Embree
# host, the command line, the installed package). Ends with one summary line over both.
set -uo pipefail
cd "$(dirname "$0")/.."
source tests/bootstrap.sh || exit 1
set +e  # bootstrap sets -e; here every step runs and the summary decides

log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo build --locked --examples || status=1
cargo test --locked --no-fail-fast --lib --tests 2>&1 | tee "$log" || status=1
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release || status=1
cmake --build build -j2 || status=1
(cd build && ctest -j2 --output-on-failure) 2>&1 | tee -a "$log" || status=1

cargo_passed=$(grep -oE '^test result: [A-Za-z]+\. [0-9]+ passed' "$log" | grep -oE '[0-9]+ passed' | awk '{s += $1} END {print s + 0}')
cargo_failed=$(grep -oE '^test result: [A-Za-z]+\. [0-9]+ passed; [0-9]+ failed' "$log" | grep -oE '[0-9]+ failed' | awk '{s += $1} END {print s + 0}')
ctest_line=$(grep -E 'tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -n 1)
ctest_failed=$(echo "$ctest_line" | grep -oE '[0-9]+ tests? failed' | grep -oE '^[0-9]+' || echo 0)
ctest_total=$(echo "$ctest_line" | grep -oE 'out of [0-9]+' | grep -oE '[0-9]+' || echo 0)
ctest_failed=${ctest_failed:-0} ctest_total=${ctest_total:-0}
passed=$((cargo_passed + ctest_total - ctest_failed))
failed=$((cargo_failed + ctest_failed))
# A step that failed without a test failing (a build error) still counts as a failure.
if [ "$status" -ne 0 ] && [ "$failed" -eq 0 ]; then failed=1; fi
echo "cargo test: $cargo_passed passed, $cargo_failed failed; ctest: $((ctest_total - ctest_failed)) passed, $ctest_failed failed"
echo "total: $passed passed, $failed failed"
[ "$failed" -eq 0 ] && [ "$status" -eq 0 ]
