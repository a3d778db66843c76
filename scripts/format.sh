#!/usr/bin/env bash
# Formats every C++ source and header of the project with .clang-format
# (clang-format from Debian). --check: change nothing, fail when a file is not
# formatted and name it.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files --cached --others --exclude-standard '*.cpp' '*.hpp' '*.h' 2>/dev/null || find libs components apps tests examples -name '*.cpp' -o -name '*.hpp')
if [ "${1:-}" = "--check" ]; then
  clang-format --dry-run --Werror "${files[@]}"
  echo "format: ${#files[@]} files formatted"
else
  clang-format -i "${files[@]}"
fi
