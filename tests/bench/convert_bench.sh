#!/usr/bin/env bash
# Whole-run benchmark of `scalestain convert` on three slides of SIZE x SIZE, 256 px JPEG tiles, each with its
# pyramid, two of them of real tissue texture tiled and mirrored by `scalestain synth --texture`, as real
# scans in bytes per pixel:
# - "ki67": the real Ki-67 scan in tests/data/ihc (a nuclear stain: DAB in a minority of nuclei), JPEG
#   quality 97, about 0.5 byte per pixel; its texture is made by tests/bench/ki67_texture.py;
# - "tissue": tests/data/skimage_ihc.png (FHL2, a cytoplasmic H-DAB stain: DAB nearly everywhere, the worst
#   case for the map's codec), JPEG quality 95, about 0.7 byte per pixel;
# - "sparse": the synthetic IHC slide (mostly glass, sparse DAB objects, 0.2 byte per pixel).
# On each slide:
# - decode-only: tests/bench/decode_only decodes exactly the frames the conversion decodes, with the same
#   reader and thread count, and nothing else: the limit a conversion can approach;
# - decode+deconvolve: the same, each frame also deconvolved into the importance map: the work every
#   Scale Stain conversion must do before gating, subsampling and encoding;
# - for each codec of CODECS: the conversion's time, its ratio to decode-only, peak RSS, and the derived
#   bytes as a share of the source's;
# - Debian's OrthancWSIDicomizer rebuilding a pyramid of the same slide (--pyramid 1 --reencode 1).
#
# Usage: tests/bench/convert_bench.sh [SIZE (default 16384)] [BUILD_DIR (default build)]
#   SIZE=50000 shows that peak RSS does not grow with the slide (it takes a while and ~5 GB of disk).
#   RUNS=N (default 3): each timed command runs N times and the median run is reported.
#   CODECS="j2k rle" (default): the derived frame codecs to measure (j2k is the default codec).
#   SLIDES="ki67 tissue sparse" (default): which slides.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
size=${1:-16384}
build=${2:-$root/build}
cli=$build/service/scalestain
decode_only=$build/tests/bench/decode_only
work=$(mktemp -d "${TMPDIR:-/tmp}/scalestain-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT
for tool in "$cli" "$decode_only"; do [[ -x $tool ]] || { echo "build first: $tool not found" >&2; exit 1; }; done
runs=${RUNS:-3}
threads=$(nproc)

# measure CMD...: runs CMD under GNU time and prints "SECONDS RSS_KIB" (CMD's output goes to out.log).
measure() {
  local log=$work/time.log
  /usr/bin/time -f "%e %M" -o "$log" "$@" >"$work/out.log" 2>&1 || { cat "$work/out.log" >&2; return 1; }
  cat "$log"
}
# median_of FOLDER CMD...: runs CMD $runs times (FOLDER, when not "-", emptied before each run) and prints the
# median run's "SECONDS RSS_KIB": a run of a few seconds varies by 10-20 % on a shared machine.
median_of() {
  local folder=$1; shift
  for ((i = 0; i < runs; i++)); do
    [[ $folder == - ]] || { rm -rf "$folder"; mkdir -p "$folder"; }
    measure "$@"
  done | sort -n | awk -v n="$runs" '{ a[NR] = $0 } END { print a[int((n + 1) / 2)] }'
}
bytes_of() { find "$1" -name '*.dcm' -printf '%s\n' | awk '{s+=$1} END {print s+0}'; }

echo "slides: ${size}x${size}, 256 px JPEG tiles; $threads threads; median of $runs runs"
for slide in ${SLIDES:-ki67 tissue sparse}; do
  case $slide in
    ki67)
      [[ -f $work/ki67.png ]] || /usr/bin/python3 "$root/tests/bench/ki67_texture.py" "$work/ki67.png"
      args=(--texture "$work/ki67.png" --quality 97) ;;
    tissue) args=(--texture "$root/tests/data/skimage_ihc.png" --quality 95) ;;
    sparse) args=(--seed 1 --density 20) ;;
    *) echo "unknown slide $slide" >&2; exit 64 ;;
  esac
  rm -rf "$work/slide"
  "$cli" synth --out "$work/slide" --width "$size" --height "$size" --tile 256 --tiff "${args[@]}" >/dev/null
  src_bytes=$(bytes_of "$work/slide")
  read -r dec_s _ < <(median_of - "$decode_only" --threads "$threads" "$work/slide")
  decoded=$(tail -n 1 "$work/out.log")
  read -r floor_s _ < <(median_of - "$decode_only" --threads "$threads" --deconvolve "$work/slide")
  awk -v n="$size" -v b="$src_bytes" -v slide="$slide" -v d="$decoded" -v f="$floor_s" -v ds="$dec_s" 'BEGIN {
    printf "\n%s slide: source %.1f MiB, %.2f byte (all levels) per base pixel\n", slide, b / 1048576, b / (n * n)
    printf "  decode-only: %.2f s (the last run: %s)\n", ds, d
    printf "  decode+deconvolve: %.2f s = %.2fx decode-only\n", f, f / ds }'
  for codec in ${CODECS:-j2k rle}; do
    read -r our_s our_kib < <(median_of "$work/derived" "$cli" convert --quiet --threads "$threads" --codec "$codec" \
      --stain H-DAB --channel dab --out "$work/derived" "$work/slide")
    derived_bytes=$(bytes_of "$work/derived")
    awk -v n="$size" -v s="$our_s" -v k="$our_kib" -v d="$dec_s" -v f="$floor_s" -v sb="$src_bytes" \
        -v db="$derived_bytes" -v codec="$codec" 'BEGIN {
      printf "  convert, %-4s %7.1f base Mpixel/s  %6.2f s = %5.2fx decode-only (%.2fx decode+deconvolve)  peak RSS %6.1f MiB  derived %.1f MiB (%.1f %% of the source)\n", \
        codec, n * n / 1e6 / s, s, s / d, s / f, k / 1024, db / 1048576, 100 * db / sb }'
  done
  if command -v OrthancWSIDicomizer >/dev/null 2>&1; then
    read -r peer_s peer_kib < <(median_of "$work/orthanc" OrthancWSIDicomizer --folder "$work/orthanc" --pyramid 1 \
      --reencode 1 --threads "$threads" "$work/slide/slide.tif")
    awk -v n="$size" -v s="$peer_s" -v k="$peer_kib" 'BEGIN {
      printf "  OrthancWSIDicomizer %7.1f base Mpixel/s  %6.2f s  peak RSS %6.1f MiB\n", n * n / 1e6 / s, s, k / 1024 }'
  else
    echo "  OrthancWSIDicomizer not installed: no comparison"
  fi
done
