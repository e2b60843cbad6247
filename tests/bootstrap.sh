#!/usr/bin/env bash
# Installs what the build needs on Debian 12 when it is missing. Safe to run again.
set -euo pipefail

need_pkgs=()
# The C++ host and the CMake build: cmake, g++, make, Embree 3, tinyobjloader, stb, Open MPI,
# assimp (glTF scenes) and tinyexr (EXR files).
for p in build-essential pkg-config ca-certificates curl cmake \
         libembree-dev libtinyobjloader-dev libstb-dev openmpi-bin libopenmpi-dev \
         libassimp-dev libtinyexr-dev; do
    dpkg -s "$p" >/dev/null 2>&1 || need_pkgs+=("$p")
done
if [ ${#need_pkgs[@]} -gt 0 ]; then
    echo "bootstrap: installing ${need_pkgs[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${need_pkgs[@]}"
fi

# Rust 1.86 or newer, from rustup (Debian 12's own rustc is 1.63, too old).
if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
fi
rust_ok() {
    command -v rustc >/dev/null 2>&1 || return 1
    local v
    v=$(rustc --version | awk '{print $2}')
    [ "$(printf '%s\n1.86.0\n' "$v" | sort -V | head -n 1)" = "1.86.0" ]
}
if ! rust_ok; then
    echo "bootstrap: installing a Rust toolchain with rustup" >&2
    curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
    export PATH="$HOME/.cargo/bin:$PATH"
    rust_ok || { echo "bootstrap: Rust >= 1.86 is required (found: $(rustc --version 2>/dev/null || echo none))" >&2; exit 1; }
fi
