#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs every test (unit, script, integration and
# browser), then links the programs once more with LTO and GCC's One Definition Rule check.
# Usage: bash tests/run.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
bash "$root/deploy/install-deps.sh"
# ccache (installed by install-deps.sh) with paths relative to the tree, so that another clone of the same
# commit rebuilds from the cache.
launcher=()
if command -v ccache >/dev/null 2>&1; then
  export CCACHE_BASEDIR=$root CCACHE_NOHASHDIR=1
  launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fi
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release "${launcher[@]}"
cmake --build "$build" -j"$(nproc)"
ctest --test-dir "$build" --output-on-failure -j"$(nproc)"
# Two different definitions of one name (an ODR violation) link silently and only show as wrong behaviour
# once the optimiser inlines differently; whole-program LTO makes GCC compare them, and -Werror=odr fails here.
cmake -S "$root" -B "$build-odr" -DCMAKE_BUILD_TYPE=Release -DSCALESTAIN_ODR_CHECK=ON "${launcher[@]}" \
  -DSCALESTAIN_BUILD_TESTS=OFF -DSCALESTAIN_BUILD_BENCHMARKS=OFF
cmake --build "$build-odr" -j"$(nproc)" --target scalestain scalestaind
echo "ODR check: scalestain and scalestaind link cleanly with -flto -Werror=odr"
