#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs the whole test suite in the debug preset
# (AddressSanitizer + UBSan, warnings as errors), including the codegen checks.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
cmake --preset debug
cmake --build --preset debug -j"$(nproc)"
ctest --preset debug -j"$(nproc)"
