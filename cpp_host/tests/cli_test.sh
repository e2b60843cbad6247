#!/usr/bin/env bash
# One case of bpm-render's command line: usage errors and bad files exit non-zero with a single
# clear line on stderr; a small render writes its PNG and PFM and prints the summary.
# Usage: cli_test.sh CASE BPM_RENDER SCENES_DIR
set -u
case_name=$1 exe=$2 scenes=$3
source "$(dirname "$0")/cli_lib.sh"

# A small lit scene in $tmp: a floor quad and a light quad facing it, its MTL and camera.
# `lit_scene NAME [EXTRA_OBJ_LINES]`: NAME.obj, NAME.mtl, NAME.camera.
lit_scene() {
    local name=$1 extra=${2:-}
    printf 'newmtl white\nKd 0.5 0.5 0.5\nnewmtl light\nKd 0 0 0\nKe 5 5 5\n' >"$tmp/$name.mtl"
    printf 'mtllib %s.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv -0.3 1 -0.3\nv 0.3 1 -0.3\nv 0.3 1 0.3\nv -0.3 1 0.3\nusemtl white\nf 1 4 3 2\nusemtl light\nf 5 6 7 8\n%b' \
        "$name" "$extra" >"$tmp/$name.obj"
    printf 'position 0 0.5 -3\nlook_at 0 0.3 0\nvfov 50\nresolution 16 16\n' >"$tmp/$name.camera"
}

renders() {  # renders ARGS...: exit 0, a PNG and a PFM
    "$exe" "$@" -o "$tmp/r.png" >"$tmp/out" 2>"$tmp/err" || { echo "render failed:"; cat "$tmp/err"; exit 1; }
    [ -s "$tmp/r.png" ] && [ -s "$tmp/r.pfm" ] || { echo "missing output files"; exit 1; }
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
item02_memory_bound)
    # Values the command line accepts but whose phases would not fit: refused before any work.
    fails "BPM_ERROR_OUT_OF_MEMORY" "$scenes/cornell_box.obj" --width 32768 --height 32768 --store kd-tree --phases 1 -q -o "$tmp/o.png"
    fails "BPM_ERROR_COUNT_OVERFLOW.*more than the HashTree store holds" "$scenes/cornell_box.obj" --width 32768 --height 32768 --phases 1 -q -o "$tmp/o.png"
    fails "BPM_ERROR_OUT_OF_MEMORY" "$scenes/cornell_box.obj" --radius-scale 1000 --phases 1 -q -o "$tmp/o.png"
    fails "BPM_ERROR_OUT_OF_MEMORY" "$scenes/cornell_box.obj" --spp 65536 --width 128 --height 128 --store kd-tree --phases 1 -q -o "$tmp/o.png"
    fails "BPM_ERROR_OUT_OF_MEMORY" "$scenes/cornell_box.obj" --memory-limit 0.001 --phases 1 -q -o "$tmp/o.png" ;;
item03_not_regular_files)
    fails "not a regular file" /dev/zero "${small[@]}"
    fails "is a directory" "$tmp" "${small[@]}"
    lit_scene s
    fails "not a regular file" "$tmp/s.obj" --camera /dev/zero "${small[@]}" ;;
item06_mtl_numbers)
    for v in 1e39 nan inf -inf; do
        lit_scene s
        sed -i "s/^Ke 5 5 5/Ke $v 5 5/" "$tmp/s.mtl"
        fails "s.mtl:5: 'Ke' value '$v' is not a finite number" "$tmp/s.obj" "${small[@]}"
    done
    lit_scene s
    sed -i "s/^Ke 5 5 5/Ke 1e38 1e38 1e38/" "$tmp/s.mtl"
    fails "BPM_ERROR_INVALID_ARGUMENT.*exceeds" "$tmp/s.obj" "${small[@]}" ;;
item08_faces)
    lit_scene s 'f 4294967297 2 3\n'
    fails "s.obj:14: face index 4294967297 is out of range" "$tmp/s.obj" "${small[@]}"
    lit_scene s 'f 0 2 3\n'
    fails "s.obj:14: face index 0 is out of range" "$tmp/s.obj" "${small[@]}"
    # A triangle at +-1e10 is not degenerate (its float cross product overflows).
    lit_scene s 'v -1e10 -5 -1e10\nv 1e10 -5 -1e10\nv 0 -5 1e10\nusemtl white\nf 9 10 11\n'
    renders "$tmp/s.obj" --width 8 --height 8 --light-paths 1000 --phases 1 -q
    if grep -q degenerate "$tmp/err"; then echo "the 1e10 triangle was dropped"; cat "$tmp/err"; exit 1; fi ;;
item09_outputs)
    lit_scene s
    fails "/dev/full: cannot write the PNG file" "$tmp/s.obj" --width 8 --height 8 --phases 1 -q -o /dev/full --hdr "$tmp/x.pfm"
    fails "/dev/full: cannot write the PFM file" "$tmp/s.obj" --width 8 --height 8 --phases 1 -q -o "$tmp/x.png" --hdr /dev/full
    fails "same file" "$tmp/s.obj" --width 8 --height 8 --phases 1 -q -o "$tmp/x.png" --hdr "$tmp/x.png"
    fails "same file" "$tmp/s.obj" --width 8 --height 8 --phases 1 -q -o "$tmp/x.png" --hdr "$tmp/../$(basename "$tmp")/x.png"
    # A missing folder is found before the render (a long one here: it would take minutes).
    start=$(date +%s)
    fails "folder $tmp/missing does not exist" "$tmp/s.obj" --width 2048 --height 2048 --phases 1000 -q -o "$tmp/missing/x.png"
    [ $(( $(date +%s) - start )) -lt 10 ] || { echo "the missing folder was found late"; exit 1; } ;;
item12_messages)
    # A missing MTL: one line that names it (not a warning per material, then "no emissive faces").
    lit_scene s
    rm "$tmp/s.mtl"
    fails "no emissive faces: its MTL file $tmp/s.mtl cannot be opened" "$tmp/s.obj" --width 8 --height 8 --phases 1 -o "$tmp/x.png"
    # Every face dropped: the reason is given.
    printf 'v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n' >"$tmp/flat.obj"
    fails "all 2 faces were dropped \(2 degenerate" "$tmp/flat.obj" "${small[@]}"
    # Thousands of faces with unknown materials: the warnings are capped.
    lit_scene s
    for k in $(seq 1 3000); do printf 'usemtl nothing%d\nf 1 2 3\n' "$k"; done >>"$tmp/s.obj"
    renders "$tmp/s.obj" --width 8 --height 8 --light-paths 1000 --phases 1
    n=$(grep -c "warning" "$tmp/err")
    [ "$n" -le 21 ] && grep -q "more warnings not shown" "$tmp/err" || { echo "$n warning lines"; head "$tmp/err"; exit 1; }
    # A camera key given twice.
    lit_scene s
    printf 'position 0 1 -3\n' >>"$tmp/s.camera"
    fails "s.camera:5: 'position' is given twice \(first on line 1\)" "$tmp/s.obj" "${small[@]}" ;;
*)
    echo "unknown case $case_name"; exit 2 ;;
esac
