#!/usr/bin/env bash
# Installs the build tree into a fresh prefix and links a program against it from outside:
#   run.sh cmake             BUILD_DIR CONSUMER_DIR   find_package(bpm), target bpm::bpm (libbpm.so)
#   run.sh cmake-static      BUILD_DIR CONSUMER_DIR   find_package(bpm), target bpm::bpm_static
#   run.sh pkg-config        BUILD_DIR CONSUMER_DIR   cc ... $(pkg-config --cflags --libs bpm)
#   run.sh pkg-config-static BUILD_DIR CONSUMER_DIR   libbpm.a and $(pkg-config --static --libs bpm)
# Each checks that the programs run, and that they need libbpm.so.0 exactly when linked shared.
set -euo pipefail
way=$1 build=$2 src=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null
lib="$tmp/prefix/lib"
[ -f "$lib/libbpm.a" ] || { echo "libbpm.a is not installed"; exit 1; }
[ "$(readlink "$lib/libbpm.so")" = libbpm.so.0 ] || { echo "libbpm.so does not link to libbpm.so.0"; exit 1; }
soname=$(readelf -d "$lib/libbpm.so.0" | sed -n 's/.*(SONAME).*\[\(.*\)\]/\1/p')
[ "$soname" = libbpm.so.0 ] || { echo "libbpm.so.0 has soname '$soname'"; exit 1; }

# needs_libbpm EXE yes|no: whether EXE asks the loader for libbpm.so.0.
needs_libbpm() {
    if readelf -d "$1" | grep -q 'NEEDED.*\[libbpm\.so\.0\]'; then has=yes; else has=no; fi
    [ "$has" = "$2" ] || { echo "$1: needs libbpm.so.0: $has, expected $2"; exit 1; }
}
case $way in
cmake|cmake-static)
    static=OFF shared=yes
    if [ "$way" = cmake-static ]; then static=ON shared=no; fi
    cmake -S "$src" -B "$tmp/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCONSUMER_STATIC=$static >/dev/null
    cmake --build "$tmp/build" >/dev/null
    for exe in consumer_c consumer_cpp; do
        needs_libbpm "$tmp/build/$exe" $shared
        "$tmp/build/$exe"
    done ;;
pkg-config)
    export PKG_CONFIG_PATH="$lib/pkgconfig"
    echo "pkg-config --cflags --libs bpm: $(pkg-config --cflags --libs bpm)"
    # shellcheck disable=SC2046
    cc -std=c99 -Wall -Wextra -Wpedantic -Werror "$src/consumer.c" $(pkg-config --cflags --libs bpm) -o "$tmp/consumer_c"
    # shellcheck disable=SC2046
    c++ -std=c++17 -Wall -Wextra -Wpedantic -Werror "$src/consumer.cpp" $(pkg-config --cflags --libs bpm) -o "$tmp/consumer_cpp"
    for exe in consumer_c consumer_cpp; do
        needs_libbpm "$tmp/$exe" yes
        LD_LIBRARY_PATH="$lib" "$tmp/$exe"
    done ;;
pkg-config-static)
    export PKG_CONFIG_PATH="$lib/pkgconfig"
    # The archive itself in place of -lbpm (which the linker would resolve to libbpm.so).
    static_libs="$(pkg-config --variable=staticlib bpm) $(pkg-config --static --libs bpm | sed 's/\(^\| \)-lbpm\( \|$\)/ /')"
    echo "static: $static_libs"
    # shellcheck disable=SC2046,SC2086
    cc -std=c99 -Wall -Wextra -Wpedantic -Werror "$src/consumer.c" $(pkg-config --cflags bpm) $static_libs -o "$tmp/consumer_c"
    # shellcheck disable=SC2046,SC2086
    c++ -std=c++17 -Wall -Wextra -Wpedantic -Werror "$src/consumer.cpp" $(pkg-config --cflags bpm) $static_libs -o "$tmp/consumer_cpp"
    for exe in consumer_c consumer_cpp; do
        needs_libbpm "$tmp/$exe" no
        "$tmp/$exe"
    done ;;
*)
    echo "unknown way $way"; exit 2 ;;
esac
