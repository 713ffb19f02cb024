#!/usr/bin/env bash
# The whole MRIO test suite: dependencies, a Release build with the unit/end-to-end tests, the
# installed package consumed from a separate project, and an ASan+UBSan build of the tests.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$(pwd)
JOBS=${JOBS:-$(nproc)}
export MRIO_SHARED_DIR=${MRIO_SHARED_DIR:-$ROOT/../shared}
"$ROOT/tools/scripts/install_deps.sh"

echo "== Release build and tests"
cmake -S "$ROOT" -B "$ROOT/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$ROOT/build" -j"$JOBS"
ctest --test-dir "$ROOT/build" --output-on-failure -j"$JOBS" --timeout 600

echo "== Install and find_package(mrio) from a separate project"
PREFIX=$(mktemp -d)
trap 'rm -rf "$PREFIX"' EXIT
cmake --install "$ROOT/build" --prefix "$PREFIX/install" >/dev/null
cmake -S "$ROOT/test/package" -B "$PREFIX/consumer" -DCMAKE_PREFIX_PATH="$PREFIX/install" >/dev/null
cmake --build "$PREFIX/consumer" -j"$JOBS" >/dev/null
"$PREFIX/consumer/mrio_consumer"
test -x "$PREFIX/install/bin/mrio" && test -f "$PREFIX/install/share/mrio/config/ti_mmwave_demo.yaml"

if [ "${MRIO_SKIP_SANITIZERS:-0}" != "1" ]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build and tests"
  # -O1 with line tables: AddressSanitizer's recommended level, and about half the compile time of
  # -O2 -g on the Eigen-heavy files (window/factors.cc: 326 -> 177 s), the largest cost of a CI run.
  cmake -S "$ROOT" -B "$ROOT/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMRIO_SANITIZE=ON \
    -DMRIO_BUILD_BENCHMARKS=OFF "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" >/dev/null
  cmake --build "$ROOT/build-asan" -j"$JOBS"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir "$ROOT/build-asan" --output-on-failure -j"$JOBS" --timeout 900
fi
echo "== all tests passed"
