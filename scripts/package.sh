#!/usr/bin/env bash
# Builds the Debian packages for the Raspberry Pi (docs/cross.md): assistd_<v>_<arch>.deb and
# ebike-plugin-sdk_<v>_<arch>.deb, cross-compiled with Debian's cross compilers.
# Usage: scripts/package.sh [arm64|armhf ...]     default: both
# Output: build/pkg/<arch>/packages/*.deb (override the root with EBIKE_PKG_BUILD_DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
root=${EBIKE_PKG_BUILD_DIR:-build/pkg}
arches=("$@")
[ ${#arches[@]} -gt 0 ] || arches=(arm64 armhf)
for arch in "${arches[@]}"; do
  case "$arch" in
    arm64 | aarch64) scripts/cross-test.sh aarch64 "$root/arm64" package ;;
    armhf) scripts/cross-test.sh armhf "$root/armhf" package ;;
    *) echo "package: unknown architecture '$arch' (arm64 | armhf)" >&2; exit 2 ;;
  esac
done
