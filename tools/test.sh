#!/usr/bin/env bash
# Fresh Debian 12 machine -> packages, build, whole test suite. Used by .ci/run.
#
# Two build trees:
#  build/       RelWithDebInfo, warnings are errors: every test (unit, integration, accuracy, package),
#               and the libFuzzer targets (clang) with a short bounded run over their corpora.
#  build-asan/  AddressSanitizer + UndefinedBehaviorSanitizer, warnings are errors: the unit and
#               integration tests again (not the long accuracy runs, which test numbers, not memory).
# SPHERED_SKIP_ASAN=1 skips the second tree (a quick local run); CI never sets it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
jobs=$(nproc)
BUILD_DIR=${BUILD_DIR:-build}
ASAN_DIR=${ASAN_DIR:-build-asan}
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

echo "== build ($BUILD_DIR)"
# -g1 (line tables): backtraces and sanitizer reports keep file:line, the build
# is ~25 % faster than with full debug information (CI has 2 cores).
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
  -DSPHERED_WERROR=ON -DSPHERED_BUILD_FUZZERS=ON "${launcher[@]}"
cmake --build "$BUILD_DIR" -j "$jobs"
echo "== tests ($BUILD_DIR)"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$jobs" --timeout 600

if [ "${SPHERED_SKIP_ASAN:-0}" != 1 ]; then
  echo "== build ($ASAN_DIR: AddressSanitizer + UndefinedBehaviorSanitizer)"
  # Without the accuracy experiments (tests/eval, accuracy-report): they test
  # numbers, not memory, and are not run here (-LE accuracy).
  cmake -S . -B "$ASAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
    -DSPHERED_SANITIZE=ON -DSPHERED_WERROR=ON -DSPHERED_BUILD_BENCHMARKS=OFF -DSPHERED_BUILD_ACCURACY=OFF "${launcher[@]}"
  cmake --build "$ASAN_DIR" -j "$jobs"
  echo "== tests ($ASAN_DIR)"
  # halt_on_error: the first report fails the test that caused it.
  ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1} \
  UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1} \
    ctest --test-dir "$ASAN_DIR" --output-on-failure -j "$jobs" --timeout 900 -LE "accuracy|package"
fi
