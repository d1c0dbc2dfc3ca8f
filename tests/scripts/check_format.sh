#!/usr/bin/env bash
# Fails when a C++ file differs from what clang-format makes of it with the repository's .clang-format.
# Usage: check_format.sh REPOSITORY_ROOT
set -u
root=${1:?usage: check_format.sh REPOSITORY_ROOT}
cd "$root" || exit 2
command -v clang-format >/dev/null || { echo "clang-format not installed (deploy/install-deps.sh installs it)"; exit 1; }
mapfile -t files < <(find pipeline platform dicom convert service tests -name '*.[ch]pp' -not -path '*/node_modules/*' | sort)
if ! clang-format --dry-run -Werror "${files[@]}"; then
  echo "run: clang-format -i \$(git ls-files '*.cpp' '*.hpp')"
  exit 1
fi
echo "clang-format: ${#files[@]} files formatted"
