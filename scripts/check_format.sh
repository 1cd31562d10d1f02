#!/usr/bin/env bash
# Checks that every C++ source in the repository is formatted by clang-format-14 with the repository's
# .clang-format (Google style, 110 columns). Exit 0 when all are; otherwise prints the offending files
# and the first differences, and exits 1. To fix: bash scripts/check_format.sh --fix
#
# Usage: bash scripts/check_format.sh [--fix]
set -euo pipefail
cd "$(dirname "$0")/.."

CLANG_FORMAT="${CLANG_FORMAT:-clang-format-14}"
if ! command -v "$CLANG_FORMAT" >/dev/null; then
  echo "check_format: $CLANG_FORMAT not found (scripts/setup.sh installs clang-format-14)" >&2
  exit 1
fi
mapfile -t files < <(git ls-files '*.cc' '*.h')
if [ "${1:-}" = "--fix" ]; then
  "$CLANG_FORMAT" -i "${files[@]}"
  echo "check_format: formatted ${#files[@]} files"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$CLANG_FORMAT" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ "${#bad[@]}" -gt 0 ]; then
  echo "check_format: ${#bad[@]} of ${#files[@]} files differ from $CLANG_FORMAT (run: bash scripts/check_format.sh --fix):"
  printf '  %s\n' "${bad[@]}"
  "$CLANG_FORMAT" --dry-run "${bad[0]}" 2>&1 | head -20
  exit 1
fi
echo "check_format: ${#files[@]} files formatted"
