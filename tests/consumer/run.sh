#!/usr/bin/env bash
# Installs the build tree into a fresh prefix and links a program against it from outside:
#   run.sh cmake      BUILD_DIR CONSUMER_DIR   find_package(bpm) and target bpm::bpm
#   run.sh pkg-config BUILD_DIR CONSUMER_DIR   cc ... $(pkg-config --cflags --libs bpm)
set -euo pipefail
way=$1 build=$2 src=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
case $way in
cmake)
    cmake -S "$src" -B "$tmp/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" >/dev/null
    cmake --build "$tmp/build" >/dev/null
    "$tmp/build/consumer_c"
    "$tmp/build/consumer_cpp" ;;
pkg-config)
    export PKG_CONFIG_PATH="$tmp/prefix/lib/pkgconfig"
    echo "pkg-config --cflags --libs bpm: $(pkg-config --cflags --libs bpm)"
    # shellcheck disable=SC2046
    cc -std=c99 -Wall -Wextra -Wpedantic -Werror "$src/consumer.c" $(pkg-config --cflags --libs bpm) -o "$tmp/consumer_c"
    "$tmp/consumer_c"
    # shellcheck disable=SC2046
    c++ -std=c++17 -Wall -Wextra -Wpedantic -Werror "$src/consumer.cpp" $(pkg-config --cflags --libs bpm) -o "$tmp/consumer_cpp"
    "$tmp/consumer_cpp" ;;
*)
    echo "unknown way $way"; exit 2 ;;
esac
