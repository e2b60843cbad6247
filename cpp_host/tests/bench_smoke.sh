#!/usr/bin/env bash
# bpm-bench on tiny images: it must finish, find the images of all store kinds equal (its exit
# status), and write the CSV (a header and 12 rows), the chart, the images and the captures
# (with the volume capture of the fog scene).
# Usage: bench_smoke.sh BPM_BENCH SCENES_DIR OUT_DIR
set -euo pipefail
exe=$1 scenes=$2 out=$3
rm -rf "$out"
"$exe" --scenes-dir "$scenes" --out "$out" --phases 2 --width 40 --light-paths 4000 \
    --scene cornell_box --scene room --scene light_guide --scene cornell_fog
rows=$(wc -l <"$out/bench.csv")
[ "$rows" -eq 13 ] || { echo "bench.csv has $rows lines, expected 13"; exit 1; }
[ -s "$out/cornell_fog.volume.capture" ] || { echo "missing the fog scene's volume capture"; exit 1; }
for s in cornell_box room light_guide; do
    [ -s "$out/$s.png" ] && [ -s "$out/$s.capture" ] || { echo "missing $s.png or $s.capture"; exit 1; }
done
[ -s "$out/bench_chart.png" ] || { echo "missing bench_chart.png"; exit 1; }
grep -q "^room,hash-tree,2," "$out/bench.csv"
