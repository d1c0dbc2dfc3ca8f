#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs every test (unit, script, integration and
# browser), then links the programs once more with LTO and GCC's One Definition Rule check.
# Usage: bash tests/run.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
bash "$root/deploy/install-deps.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j"$(nproc)"
ctest --test-dir "$build" --output-on-failure -j"$(nproc)"
# Two different definitions of one name (an ODR violation) link silently and only show as wrong behaviour
# once the optimiser inlines differently; whole-program LTO makes GCC compare them, and -Werror=odr fails here.
cmake -S "$root" -B "$build-odr" -DCMAKE_BUILD_TYPE=Release -DSCALESTAIN_ODR_CHECK=ON \
  -DSCALESTAIN_BUILD_TESTS=OFF -DSCALESTAIN_BUILD_BENCHMARKS=OFF
cmake --build "$build-odr" -j"$(nproc)" --target scalestain scalestaind
echo "ODR check: scalestain and scalestaind link cleanly with -flto -Werror=odr"
