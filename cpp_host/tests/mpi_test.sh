#!/usr/bin/env bash
# bpm-render under mpirun. Usage: mpi_test.sh CASE BPM_RENDER HOST_TESTS SCENES_DIR MPIRUN
#   equal_images  2 and 3 ranks give the single-process image of the same phases (rel. 1e-5)
#   time_budget   2 ranks with --time: one image, phases from both ranks
#   failing_rank  a rank without its scene fails the run, naming the rank; no image is written
set -u
case_name=$1 exe=$2 host_tests=$3 scenes=$4 mpirun=$5
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
mpi=("$mpirun" --allow-run-as-root --oversubscribe)
args=("$scenes/cornell_box.obj" --width 48 --height 48 --light-paths 10000 --seed 7)
case $case_name in
equal_images)
    "$exe" "${args[@]}" --phases 9 -q -o "$tmp/single.png" || exit 1
    for n in 2 3; do
        "${mpi[@]}" -n $n "$exe" "${args[@]}" --phases 9 -o "$tmp/mpi$n.png" >"$tmp/out$n" 2>&1 || { cat "$tmp/out$n"; exit 1; }
        grep -q "^phases      9 in" "$tmp/out$n" || { cat "$tmp/out$n"; exit 1; }
        "$host_tests" --compare-pfm "$tmp/single.pfm" "$tmp/mpi$n.pfm" 1e-5 || exit 1
    done ;;
time_budget)
    "${mpi[@]}" -n 2 "$exe" "${args[@]}" --time 1 -o "$tmp/t.png" >"$tmp/out" 2>&1 || { cat "$tmp/out"; exit 1; }
    cat "$tmp/out"
    [ -s "$tmp/t.png" ] && [ -s "$tmp/t.pfm" ] || exit 1
    grep -qE "rank 0: [1-9][0-9]* phases" "$tmp/out" && grep -qE "rank 1: [1-9][0-9]* phases" "$tmp/out" ;;
failing_rank)
    # MPMD: rank 1 is given a scene that does not exist on its machine.
    "${mpi[@]}" -n 1 "$exe" "${args[@]}" --phases 4 -o "$tmp/f.png" : \
        -n 1 "$exe" "$tmp/nowhere.obj" --width 48 --height 48 --phases 4 -o "$tmp/f.png" >"$tmp/out" 2>&1
    rc=$?
    cat "$tmp/out"
    [ "$rc" -ne 0 ] || { echo "expected failure"; exit 1; }
    grep -q "rank 1 of 2: .*nowhere.obj: cannot open the file" "$tmp/out" || exit 1
    [ ! -e "$tmp/f.png" ] || { echo "an image was written"; exit 1; } ;;
*)
    echo "unknown case $case_name"; exit 2 ;;
esac
