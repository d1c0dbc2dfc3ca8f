#!/usr/bin/env bash
# Builds the Debian package build/scalestain_VERSION-1_ARCH.deb (deploy/cmake/packaging.cmake): the dependencies
# and the viewer bundle (deploy/install-deps.sh), then only the two programs, then CPack. Install it with
# `apt-get install ./build/scalestain_*.deb`. (`cmake --build build --target package` does the same after
# building every target, the tests included.)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash deploy/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)" --target scalestain scalestaind
(cd build && cpack -G DEB)
