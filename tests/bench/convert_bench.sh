#!/usr/bin/env bash
# Whole-run benchmark: converts a synthetic IHC slide with `scalestain convert` (every sensitivity pyramid,
# lossless output) and, on the same slide, lets Debian's OrthancWSIDicomizer rebuild a pyramid
# (--pyramid 1 --reencode 1). Prints base-level megapixels per second and peak RSS of both, their ratio,
# and the derived bytes as a percentage of the source's.
#
# Usage: tests/bench/convert_bench.sh [SIZE (default 16384)] [BUILD_DIR (default build)]
#   SIZE=50000 shows that peak RSS does not grow with the slide (it takes a while and ~5 GB of disk).
#   RUNS=N (default 3): each conversion runs N times and the median run is reported.
#   CODEC=NAME: derived frames in that codec (default: the CLI's default, JPEG 2000 lossless).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
size=${1:-16384}
build=${2:-$root/build}
cli=$build/service/scalestain
work=$(mktemp -d "${TMPDIR:-/tmp}/scalestain-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT
[[ -x $cli ]] || { echo "build first: $cli not found" >&2; exit 1; }

# measure CMD...: runs CMD under GNU time and prints "SECONDS RSS_KIB" (CMD's output goes to out.log).
measure() {
  local log=$work/time.log
  /usr/bin/time -f "%e %M" -o "$log" "$@" >"$work/out.log" 2>&1 || { cat "$work/out.log" >&2; return 1; }
  cat "$log"
}
# median_of CLEANUP CMD...: runs CMD $runs times (CLEANUP, a folder, removed before each run) and prints the
# median run's "SECONDS RSS_KIB": a run of a few seconds varies by 10-20 % on a shared machine.
runs=${RUNS:-3}
median_of() {
  local folder=$1; shift
  for ((i = 0; i < runs; i++)); do rm -rf "$folder"; mkdir -p "$folder"; measure "$@"; done | sort -n | \
    awk -v n="$runs" '{ a[NR] = $0 } END { print a[int((n + 1) / 2)] }'
}

echo "slide: ${size}x${size} synthetic IHC (seed 1, sparse DAB), 256 px JPEG tiles; median of $runs runs"
measure "$cli" synth --out "$work/slide" --width "$size" --height "$size" --tile 256 --seed 1 --density 20 --tiff >/dev/null
src_bytes=$(find "$work/slide" -name '*.dcm' -printf '%s\n' | awk '{s+=$1} END {print s}')

# The default conversion: every sensitivity pyramid, lossless, each without its start level.
codec_args=()
[[ -n ${CODEC:-} ]] && codec_args=(--codec "$CODEC")
echo "derived codec: ${CODEC:-the default}"
read -r our_s our_kib < <(median_of "$work/derived" "$cli" convert --quiet --stain H-DAB --channel dab \
  "${codec_args[@]}" --out "$work/derived" "$work/slide")
tail -n 1 "$work/out.log"
derived_bytes=$(find "$work/derived" -name '*.dcm' -printf '%s\n' | awk '{s+=$1} END {print s}')
rm -rf "$work/derived"
# With each pyramid's start level as well (four times the pixels).
read -r keep_s keep_kib < <(median_of "$work/derived-keep" "$cli" convert --quiet --keep-start-level "${codec_args[@]}" \
  --stain H-DAB --channel dab --out "$work/derived-keep" "$work/slide")
keep_bytes=$(find "$work/derived-keep" -name '*.dcm' -printf '%s\n' | awk '{s+=$1} END {print s}')
rm -rf "$work/derived-keep"

peer=none
if command -v OrthancWSIDicomizer >/dev/null 2>&1; then
  read -r peer_s peer_kib < <(median_of "$work/orthanc" OrthancWSIDicomizer --folder "$work/orthanc" --pyramid 1 \
    --reencode 1 --threads "$(nproc)" "$work/slide/slide.tif")
  peer=ok
fi

awk -v n="$size" -v s="$our_s" -v k="$our_kib" -v ps="${peer_s:-0}" -v pk="${peer_kib:-0}" -v peer="$peer" \
    -v sb="$src_bytes" -v db="$derived_bytes" -v os="$keep_s" -v ok="$keep_kib" -v ob="$keep_bytes" 'BEGIN {
  mp = n * n / 1e6
  printf "scalestain convert:   %8.1f base-level Mpixel/s  %6.1f s  peak RSS %7.1f MiB\n", mp / s, s, k / 1024
  if (peer == "ok") {
    printf "OrthancWSIDicomizer:  %8.1f base-level Mpixel/s  %6.1f s  peak RSS %7.1f MiB\n", mp / ps, ps, pk / 1024
    printf "ratio (scalestain / OrthancWSIDicomizer): %.2fx\n", ps / s
  } else print "OrthancWSIDicomizer not installed: no comparison"
  printf "derived bytes: %.1f MiB = %.1f %% of the source series (%.1f MiB)\n", db / 1048576, 100 * db / sb, sb / 1048576
  printf "with --keep-start-level: %8.1f base-level Mpixel/s  %6.1f s  peak RSS %7.1f MiB  %.1f MiB = %.1f %% of the source\n", \
    mp / os, os, ok / 1024, ob / 1048576, 100 * ob / sb
}'
