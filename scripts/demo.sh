#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds the release preset and runs the simulator over
# Ho et al.'s 30 s scenario with every assist law, in float and in fixed point.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup-debian.sh
cmake --preset release
cmake --build --preset release -j"$(nproc)" --target ebike-sim
build/release/service/simcli/ebike-sim --scenario core_float/scenarios/ho_30s_30cpm.toml --law all --numeric both "$@"
