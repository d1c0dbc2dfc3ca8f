#!/usr/bin/env bash
# Long libFuzzer runs of the fuzz targets (tests/fuzz/CMakeLists.txt): configures a clang build with
# -DSCALESTAIN_FUZZ=ON (AddressSanitizer, UndefinedBehaviorSanitizer) in BUILD, builds the fuzz_* targets
# only, and runs each for SECONDS on a working copy of its committed corpus seeded with tests/data/dicom.
# Prints per target the executions per second, the corpus growth and the findings (crash-, leak-, oom-,
# timeout- files in WORK/<target>/findings); a finding belongs, minimised, in tests/fuzz/corpus/<target>
# so that the normal test suite replays it from then on.
# Usage: tests/fuzz/run_long.sh [SECONDS per target, default 600] [TARGET ...]
# Environment: BUILD (default build-fuzz), WORK (default BUILD/fuzz-work), JOBS (default 2).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
seconds=${1:-600}
shift || true
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=(instance_validator instance_parser frame_decoders)
build=${BUILD:-$root/build-fuzz}
work=${WORK:-$build/fuzz-work}
command -v clang++ >/dev/null || { echo "clang++ is missing: bash deploy/install-deps.sh installs it" >&2; exit 1; }

CC=clang CXX=clang++ cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSCALESTAIN_FUZZ=ON \
  -DSCALESTAIN_BUILD_TESTS=OFF -DSCALESTAIN_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"${JOBS:-2}" --target "${targets[@]/#/fuzz_}"

status=0
for target in "${targets[@]}"; do
  dir=$work/$target
  rm -rf "$dir" && mkdir -p "$dir/corpus" "$dir/findings"
  cp "$root/tests/fuzz/corpus/$target"/* "$dir/corpus/"
  seeds=()
  [[ $target == frame_decoders ]] || seeds=("$root/tests/data/dicom")
  before=$(ls "$dir/corpus" | wc -l)
  # Leaks are not findings here: DCMTK keeps its dictionary and codec registrations until exit.
  ASAN_OPTIONS=detect_leaks=0 "$build/tests/fuzz/fuzz_$target" "$dir/corpus" "${seeds[@]}" \
    -max_total_time="$seconds" -max_len=1048576 -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
    -artifact_prefix="$dir/findings/" >"$dir/log.txt" 2>&1 || true
  execs=$(grep -oE 'stat::number_of_executed_units: *[0-9]+' "$dir/log.txt" | grep -oE '[0-9]+$' || echo 0)
  speed=$(grep -oE 'stat::average_exec_per_sec: *[0-9]+' "$dir/log.txt" | grep -oE '[0-9]+$' || echo 0)
  after=$(ls "$dir/corpus" | wc -l)
  findings=$(ls "$dir/findings" | wc -l)
  printf '%s: %s executions in %s s, %s exec/s, corpus %s -> %s, %s findings\n' \
    "$target" "$execs" "$seconds" "$speed" "$before" "$after" "$findings"
  if ((findings > 0)); then
    status=1
    ls "$dir/findings" | sed 's/^/  /'
    grep -m3 -E 'ERROR: (AddressSanitizer|libFuzzer|UndefinedBehaviorSanitizer)|runtime error' "$dir/log.txt" | sed 's/^/  /' || true
  fi
done
exit $status
