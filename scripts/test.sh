#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and runs the whole test suite in the debug preset
# (AddressSanitizer + UBSan, warnings as errors), including the codegen checks.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
cmake --preset debug
cmake --build --preset debug -j"$(nproc)"
log=build/debug/ctest-output.log
ctest --preset debug -j"$(nproc)" 2>&1 | tee "$log"
# A skipped test passed nothing: name them, so that a CPU without AVX-512 (the fixed EKF's
# vector kernels, tests/cvt/ekf_simd_test.cpp) or a missing tool is seen, not mistaken for a pass.
if grep -q '(Skipped)' "$log"; then
  echo "NOTE: $(grep -c '(Skipped)' "$log") test(s) skipped on this machine (not checked here):"
  grep '(Skipped)' "$log" | sed 's/^/  /'
fi
