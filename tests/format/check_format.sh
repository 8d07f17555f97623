#!/bin/sh
# Every C++ source of the tree obeys .clang-format, as clang-format 14 (Debian
# 12's) formats it; a different major version formats differently, so only 14
# is asked. --self-test: a misformatted file is refused (the check can fail).
set -eu
root=$1
fmt=$(command -v clang-format-14 || true)
if [ -z "$fmt" ]; then
  echo "clang-format-14 not found: install it with tools/install-deps.sh (package clang-format-14)" >&2
  exit 1
fi
if [ "${2:-}" = "--self-test" ]; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  cp "$root/.clang-format" "$tmp/"
  printf 'int  f( int a ){return a;}\n' > "$tmp/bad.cpp"
  if "$fmt" --dry-run --Werror "$tmp/bad.cpp" 2>/dev/null; then
    echo "a misformatted file was accepted" >&2
    exit 1
  fi
  echo "a misformatted file is refused"
  exit 0
fi
cd "$root"
files=$(find src include tests tools bench \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) \
          -not -path 'tests/fuzz/corpus/*' | sort)
n=$(echo "$files" | wc -l)
# shellcheck disable=SC2086
if ! "$fmt" --dry-run --Werror $files; then
  echo "not formatted: run  clang-format-14 -i \$(find src include tests tools bench -name '*.[ch]pp')" >&2
  exit 1
fi
echo "format clean ($n files)"
