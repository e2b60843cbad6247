#!/usr/bin/env bash
# Golden images: every shipped scene rendered small, with a fixed seed and a few phases, by
# both integrators, must equal the recorded image up to floating-point summation order.
# A change that is meant to change images re-records them (and says why in its commit).
# Usage: golden_test.sh check|record BPM_RENDER HOST_TESTS SCENES_DIR GOLDEN_DIR [SCENE...]
set -euo pipefail
# Embree's AVX-512 and AVX2 kernels round some hit distances differently (the room differs by
# 0.9% in a pixel), so the images are recorded and checked with its AVX2 kernels, which every
# machine that runs bpm has (the library needs AVX2 too).
export BPM_EMBREE_CONFIG=${BPM_EMBREE_CONFIG:-isa=avx2}
mode=$1 exe=$2 host_tests=$3 scenes=$4 golden=$5
shift 5
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(cornell_box room light_guide cornell_fog fog_caustic caustic_glass)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
common=(--width 40 --height 30 --seed 7 --threads 2 --light-paths 4000 -q)
status=0
for name in "${names[@]}"; do
    for integrator in photon path; do
        case $integrator in
        photon) args=(--phases 3) ;;
        path) args=(--phases 2 --integrator path) ;;
        esac
        out="$tmp/$name.$integrator.png"
        "$exe" "$scenes/$name.obj" "${common[@]}" "${args[@]}" -o "$out" >/dev/null
        want="$golden/$name.$integrator.pfm"
        if [ "$mode" = record ]; then
            cp "$tmp/$name.$integrator.pfm" "$want"
            echo "recorded $want"
        elif ! "$host_tests" --compare-pfm "$want" "$tmp/$name.$integrator.pfm" 1e-4; then
            echo "FAIL: $name ($integrator) differs from $want"
            status=1
        else
            echo "ok: $name ($integrator)"
        fi
    done
done
exit $status
