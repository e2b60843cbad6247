#!/usr/bin/env bash
# bpm-bench on tiny images: it must finish, find the images of all store kinds equal (its exit
# status), and write the CSV (a header and 9 rows), the chart, three images and three captures.
# Usage: bench_smoke.sh BPM_BENCH SCENES_DIR OUT_DIR
set -euo pipefail
exe=$1 scenes=$2 out=$3
rm -rf "$out"
"$exe" --scenes-dir "$scenes" --out "$out" --phases 2 --width 40 --light-paths 4000
rows=$(wc -l <"$out/bench.csv")
[ "$rows" -eq 10 ] || { echo "bench.csv has $rows lines, expected 10"; exit 1; }
for s in cornell_box room light_guide; do
    [ -s "$out/$s.png" ] && [ -s "$out/$s.capture" ] || { echo "missing $s.png or $s.capture"; exit 1; }
done
[ -s "$out/bench_chart.png" ] || { echo "missing bench_chart.png"; exit 1; }
grep -q "^room,hash-tree,2," "$out/bench.csv"
