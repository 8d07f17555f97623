#!/usr/bin/env bash
# Fresh Debian 12 machine -> packages, build, then sphered on the simulator with
# the shipped demo config, printing one JSON line of measurements per frame.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
cmake --build "$BUILD_DIR" -j "$(nproc)" --target sphered
exec "$BUILD_DIR/src/sphered" --config config/sphered-sim.yaml "$@"
