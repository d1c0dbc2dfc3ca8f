#!/usr/bin/env bash
# Fails when a file includes a header its module may not depend on. The layers point one way:
#   service -> dicom -> pipeline; inside pipeline/, codecs -> pixels (pipeline/ itself) -> base (the error type,
#   the thread pool, files, durability, digests); inside service/, convert/ is what jobs/, daemon/ and cli/ share
#   and synth/ (the synthetic slides) is for cli/ and the tests only: the daemon never links it; publish/ (a
#   result into the store and the outbox) sits between jobs/ and store/, forward/, convert/.
# Inside a layer, each folder is a module, and the table below lists the modules each one may include.
# Beyond the table:
#   - headers in a folder named detail/ are private to the module that holds that folder, and headers that
#     include DCMTK are private to dicom/;
#   - only dicom/ includes DCMTK; only pipeline/codecs/ includes the codec libraries; only service/common/ includes
#     SQLite and libpq; only service/http/ (and the daemon, for its signals) includes Boost.Asio/Beast; sockets only in
#     dicom/net/ and service/;
#   - nlohmann-json only in dicom/ and service/: pipeline/ computes pixels and writes no JSON documents. Every
#     JSON text the daemon sends or logs is spelled by service/common/json_text.hpp (dicom/ hands out the DICOM
#     JSON model as nlohmann::ordered_json values and never spells text); service/synth/ dumps its ground
#     truth file (numbers and fixed names) itself.
# Usage: check_module_boundaries.sh REPOSITORY_ROOT
set -u
root=${1:?usage: check_module_boundaries.sh REPOSITORY_ROOT}
cd "$root" || exit 2

declare -A allowed=(
  [pipeline/base]="pipeline/base"
  [pipeline]="pipeline/base pipeline"
  [pipeline/codecs]="pipeline/base pipeline pipeline/codecs"
  [dicom/core]="pipeline/base pipeline pipeline/codecs dicom/core"
  [dicom/read]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read"
  [dicom/write]="pipeline/base pipeline pipeline/codecs dicom/core dicom/write"
  [dicom/net]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read dicom/net"
  [service/convert]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read dicom/write service/convert"
  [service/synth]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read dicom/write service/convert service/synth"
  [service/common]="pipeline/base pipeline pipeline/codecs service/common"
  [service/store]="pipeline/base pipeline pipeline/codecs dicom/core service/common service/store"
  [service/forward]="pipeline/base pipeline pipeline/codecs dicom/core dicom/net service/common service/forward"
  [service/publish]="pipeline/base pipeline pipeline/codecs dicom/core dicom/write service/convert service/common service/store service/forward service/publish"
  [service/jobs]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read service/convert service/common service/store service/forward service/publish service/jobs"
  [service/dimse]="pipeline/base pipeline pipeline/codecs dicom/core dicom/net service/common service/store service/forward service/jobs service/dimse"
  [service/http]="pipeline/base pipeline pipeline/codecs dicom/core service/common service/store service/forward service/jobs service/http"
  [service/dicomweb]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read dicom/net service/common service/store service/forward service/jobs service/dimse service/http service/dicomweb"
  [service/daemon]="pipeline/base pipeline pipeline/codecs dicom/core dicom/net dicom/write service/convert service/common service/store service/forward service/jobs service/dimse service/http service/dicomweb service/daemon"
  [service/cli]="pipeline/base pipeline pipeline/codecs dicom/core dicom/read dicom/write service/convert service/synth service/common service/http service/cli"
)

module_of() {  # the module a path belongs to: the first two folders under dicom/, service/ and pipeline/ (but
  # pipeline/detail/ is pipeline's own), else the first
  case $1 in
    pipeline/detail/*) echo pipeline ;;
    dicom/*/* | service/*/* | pipeline/*/*) echo "${1%%/*}/$(cut -d/ -f2 <<<"$1")" ;;
    *) echo "${1%%/*}" ;;
  esac
}

failures=0
fail() { echo "$1"; failures=$((failures + 1)); }
checked=0
while IFS= read -r file; do
  checked=$((checked + 1))
  mod=$(module_of "$file")
  if [[ -z ${allowed[$mod]+x} ]]; then
    fail "$file: folder $mod is not a module of the table in tests/scripts/check_module_boundaries.sh"
    continue
  fi
  while IFS= read -r line; do
    lineno=${line%%:*}
    header=$(sed -E 's/.*#include[[:space:]]*[<"]([^">]+)[">].*/\1/' <<<"$line")
    case $header in
      dcmtk/*) [[ $mod == dicom/* ]] || fail "$file:$lineno: DCMTK ($header) belongs in dicom/" ;;
      turbojpeg.h | jpeglib.h | openjpeg.h | png.h)
        [[ $mod == pipeline/codecs ]] || fail "$file:$lineno: codec library ($header) belongs in pipeline/codecs/" ;;
      sqlite3.h | libpq-fe.h)
        [[ $mod == service/common ]] || fail "$file:$lineno: the database libraries ($header) belong in service/common/" ;;
      boost/beast* | boost/asio*)
        [[ $mod == service/http || $mod == service/daemon ]] ||
          fail "$file:$lineno: Boost.Asio/Beast ($header) belongs in service/http/ (and the daemon's signals)" ;;
      nlohmann/*) [[ $mod == dicom/* || $mod == service/* ]] || fail "$file:$lineno: nlohmann-json ($header) is not for $mod" ;;
      sys/socket.h | netinet/* | arpa/inet.h)
        [[ $mod == dicom/net || $mod == service/* ]] || fail "$file:$lineno: sockets ($header) are not for $mod" ;;
    esac
    [[ $header == */* && -f $header ]] || continue  # a system header, or one of the same folder
    target=$(module_of "$header")
    if [[ $header == */detail/* && $target != "$mod" ]]; then
      fail "$file:$lineno: $header is private to $target"
    elif [[ $mod != dicom/* ]] && grep -qE '#include[[:space:]]*<dcmtk/' "$header"; then
      fail "$file:$lineno: $header brings DCMTK types out of dicom/"
    elif [[ " ${allowed[$mod]} " != *" $target "* ]]; then
      fail "$file:$lineno: $mod may not include $header (module $target)"
    fi
  done < <(grep -nE '^[[:space:]]*#include' "$file")
done < <(find pipeline dicom service -name '*.[ch]pp' -not -path '*/node_modules/*' | sort)

if ((failures > 0)); then
  echo "$failures include(s) cross a module boundary"
  exit 1
fi
echo "module boundaries clean: $checked files checked"
