#!/usr/bin/env bash
# Builds everything and renders the default scene. Until the Embree host bpm-render exists,
# it builds the library and shows what the photon stores do on this machine.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/bootstrap.sh
cargo build --release --locked
echo "built: target/release/libbpm.a, target/release/libbpm.so, include/bpm.h"
if [ -x build/cpp_host/bpm-render ]; then
    build/cpp_host/bpm-render cpp_host/scenes/cornell_box.obj -o cornell_box.png
else
    echo "bpm-render (the Embree host) is not part of this build yet; running the store benchmark instead:"
    cargo run --release --locked --example store_bench -- --sizes 100000 --points 50000 --segments 5000
fi
