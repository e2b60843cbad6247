#!/usr/bin/env bash
# Installs what the build needs on Debian 12 when it is missing. Safe to run again.
set -euo pipefail

need_pkgs=()
for p in build-essential pkg-config; do
    dpkg -s "$p" >/dev/null 2>&1 || need_pkgs+=("$p")
done
if ! command -v cargo >/dev/null 2>&1 && [ ! -x "$HOME/.cargo/bin/cargo" ]; then
    # Debian's own toolchain; a rustup toolchain, when present, is preferred (see README).
    need_pkgs+=(cargo rustc)
fi
if [ ${#need_pkgs[@]} -gt 0 ]; then
    echo "bootstrap: installing ${need_pkgs[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${need_pkgs[@]}"
fi
if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
fi
