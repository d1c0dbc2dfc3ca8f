#!/usr/bin/env bash
# Installs every Debian 12 package that building, running and testing scalestain need.
# Idempotent and non-interactive; run as root (or through sudo).
set -euo pipefail

packages=(
  # build
  build-essential cmake pkg-config git clang-format ccache
  # fuzzing (tests/fuzz/run_long.sh): clang with libFuzzer and the sanitizers
  clang libclang-rt-14-dev
  # pipeline codecs (OpenJPH: HTJ2K; its ojph_expand is the tests' independent decoder)
  libturbojpeg0-dev libjpeg62-turbo-dev libopenjp2-7-dev libpng-dev libopenjph-dev openjph-tools
  # DICOM, network, storage
  libdcmtk-dev dcmtk libssl-dev libboost-dev libboost-system-dev libsqlite3-dev sqlite3 libtomlplusplus-dev
  # the PostgreSQL index (database.url): libpq, and the server the tests start in temporary folders
  libpq-dev postgresql
  # the JSON the daemon writes (job API, DICOMweb)
  nlohmann-json3-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  # independent checks: scikit-image for colour deconvolution, pydicom for DICOM, dciodvfy for validation
  python3 python3-numpy python3-scipy python3-skimage python3-pil python3-pydicom dicom3tools
  # peers for integration tests and the benchmark comparison
  orthanc orthanc-wsi
  # viewer checks (tests/browser): Orthanc's DICOMweb, Chromium driven by npm's playwright-core
  orthanc-dicomweb chromium nodejs
  # the demo (HTTP job API), and checks of deploy/ (promtool from prometheus, systemd-analyze from systemd)
  curl jq prometheus systemd
  # the HTTPS tests' certificate authority (openssl req / x509)
  openssl
  # the Debian package (cmake/packaging.cmake): dpkg-shlibdeps (dpkg-dev) and file for CPack's Depends,
  # lintian for its check (tests/integration/test_package_deb.py)
  dpkg-dev file lintian
)

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# The browser tests' npm packages (pinned in tests/browser/package-lock.json); npm comes with nodejs from some
# sources, from Debian's npm package otherwise.
root=$(cd "$(dirname "$0")/.." && pwd)
browser_npm() {
  command -v npm >/dev/null 2>&1 || $SUDO apt-get install -y -q --no-install-recommends npm
  if [[ ! -d "$root/tests/browser/node_modules/dicom-microscopy-viewer" ]]; then
    (cd "$root/tests/browser" && npm ci --no-audit --no-fund)
  fi
}
# The browser viewer (service/viewer): its npm packages (pinned in its package-lock.json) and its bundle, the
# static files in service/viewer/dist that the daemon serves; rebuilt on every run (a second, seconds at most).
viewer_npm() {
  if [[ ! -d "$root/service/viewer/node_modules/ol" ]]; then
    (cd "$root/service/viewer" && npm ci --no-audit --no-fund)
  fi
  (cd "$root/service/viewer" && npm run --silent build)
}

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  browser_npm
  viewer_npm
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
# The orthanc and prometheus packages start their own services (4242/8042, 9090); the tests start their own
# instances on other ports and need neither.
for service in orthanc prometheus; do
  if command -v systemctl >/dev/null 2>&1 && systemctl is-active --quiet "$service" 2>/dev/null; then
    $SUDO systemctl stop "$service" || true
  fi
done
browser_npm
viewer_npm
