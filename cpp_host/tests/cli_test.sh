#!/usr/bin/env bash
# One case of bpm-render's command line: usage errors and bad files exit non-zero with a single
# clear line on stderr; a small render writes its PNG and PFM and prints the summary.
# Usage: cli_test.sh CASE BPM_RENDER SCENES_DIR
set -u
case_name=$1 exe=$2 scenes=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

fails() {  # fails EXPECTED_MESSAGE_REGEX ARGS...: non-zero exit, one stderr line matching
    local want=$1
    shift
    "$exe" "$@" >"$tmp/out" 2>"$tmp/err"
    local rc=$?
    local lines
    lines=$(wc -l <"$tmp/err")
    if [ "$rc" -eq 0 ]; then echo "expected failure, got exit 0: $*"; exit 1; fi
    if [ "$lines" -ne 1 ]; then echo "expected one line on stderr, got $lines:"; cat "$tmp/err"; exit 1; fi
    if ! grep -qE "^bpm-render: .*$want" "$tmp/err"; then echo "stderr does not match '$want':"; cat "$tmp/err"; exit 1; fi
    echo "exit $rc: $(cat "$tmp/err")"
}

small=(--width 16 --height 16 --light-paths 2000 --phases 1 -q -o "$tmp/o.png")
case $case_name in
help)
    "$exe" --help >"$tmp/out" || exit 1
    grep -q "usage: bpm-render" "$tmp/out" && grep -q -- "--store" "$tmp/out" ;;
missing_scene)
    fails "cannot open" "$tmp/nothing.obj" "${small[@]}" ;;
malformed_obj)
    printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n' >"$tmp/bad.obj"
    fails "out of range" "$tmp/bad.obj" "${small[@]}" ;;
no_triangles)
    printf 'this is not an OBJ file\n' >"$tmp/text.obj"
    fails "no triangles" "$tmp/text.obj" "${small[@]}" ;;
unknown_flag)
    fails "unknown option '--fast'" "$scenes/cornell_box.obj" --fast ;;
negative_phases)
    fails "--phases: expected an integer" "$scenes/cornell_box.obj" --phases -3 ;;
bad_store)
    fails "--store: unknown value 'octree'" "$scenes/cornell_box.obj" --store octree ;;
phases_and_time)
    fails "give one of them" "$scenes/cornell_box.obj" --phases 2 --time 1 ;;
missing_value)
    fails "--width: needs a value" "$scenes/cornell_box.obj" --width ;;
bad_camera)
    printf 'position 0 0 0\nlook_at 0 0 0\n' >"$tmp/same.camera"
    fails "BPM_ERROR_INVALID_ARGUMENT" "$scenes/cornell_box.obj" --camera "$tmp/same.camera" "${small[@]}" ;;
render_small)
    "$exe" "$scenes/cornell_box.obj" --width 24 --height 24 --light-paths 5000 --phases 2 --store kd-tree \
        -o "$tmp/o.png" >"$tmp/out" 2>"$tmp/err" || { cat "$tmp/err"; exit 1; }
    cat "$tmp/out"
    [ -s "$tmp/o.png" ] && [ -s "$tmp/o.pfm" ] || { echo "missing output files"; exit 1; }
    grep -q "^phases      2 in" "$tmp/out" && grep -q "photon search" "$tmp/out" && grep -q "store kd-tree" "$tmp/out" ;;
render_fog)
    "$exe" "$scenes/cornell_fog.obj" --width 24 --height 24 --light-paths 5000 --phases 2 \
        -o "$tmp/o.png" >"$tmp/out" 2>"$tmp/err" || { cat "$tmp/err"; exit 1; }
    cat "$tmp/out"
    grep -q "^media       1, ambient fog" "$tmp/out" && grep -qE "[1-9][0-9]* volume photons" "$tmp/out" ;;
*)
    echo "unknown case $case_name"; exit 2 ;;
esac
