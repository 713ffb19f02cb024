#!/usr/bin/env bash
# The built-in demo: installs the packages, builds MRIO, simulates the paper's tunnel loop (six
# radars, Pixhawk-grade IMU with cold-tunnel drift), runs every estimator on it, prints the
# paper's result table and writes plots. Nothing to download.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$(pwd)
JOBS=${JOBS:-$(nproc)}
"$ROOT/tools/scripts/install_deps.sh"
cmake -S "$ROOT" -B "$ROOT/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$ROOT/build" -j"$JOBS" --target mrio
exec "$ROOT/build/tools/mrio" demo --out "${1:-$ROOT/demo_out}"
