#!/usr/bin/env bash
# One case of bpm-render with glTF scenes and EXR files: a bad glTF, a missing texture and an
# EXR path that cannot be written each end the run with one clear line on stderr; the shipped
# textured glTF demo renders (small) to an EXR.
# Usage: format_cli_test.sh CASE BPM_RENDER SCENES_DIR
set -u
case_name=$1 exe=$2 scenes=$3
source "$(dirname "$0")/cli_lib.sh"

small=(--width 16 --height 12 --light-paths 2000 --phases 1 -q)
case $case_name in
bad_gltf)
    printf '{"asset": {"version": "2.0"}, "meshes": [ {' >"$tmp/bad.gltf"
    fails "bad.gltf: not a glTF file" "$tmp/bad.gltf" "${small[@]}" -o "$tmp/o.png" ;;
missing_texture)
    cp "$scenes/textured_room.gltf" "$scenes/textured_room.bin" "$scenes/tiles.png" "$tmp/"
    fails "material 'checker_floor': .*checker.png: cannot open the texture file" \
        "$tmp/textured_room.gltf" "${small[@]}" -o "$tmp/o.png" ;;
bad_exr_path)
    fails "x.exr: cannot write the image: the folder .* does not exist" "$scenes/textured_room.gltf" "${small[@]}" -o "$tmp/o.png" \
        --hdr "$tmp/no/such/dir/x.exr" ;;
render_gltf_demo)
    "$exe" "$scenes/textured_room.gltf" "${small[@]}" -o "$tmp/room.exr" || exit 1
    [ -s "$tmp/room.exr" ] || { echo "no EXR written"; exit 1; }
    [ ! -e "$tmp/room.png" ] && [ ! -e "$tmp/room.pfm" ] || { echo "-o X.exr wrote other files"; exit 1; }
    head -c 4 "$tmp/room.exr" | od -An -tx1 | grep -q "76 2f 31 01" || { echo "not an OpenEXR file"; exit 1; } ;;
*)
    echo "unknown case $case_name"; exit 2 ;;
esac
