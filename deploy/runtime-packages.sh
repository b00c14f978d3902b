#!/bin/sh
# The Debian packages that hold the shared libraries the given programs link directly (their
# ELF NEEDED entries, found where the loader finds them, then dpkg -S), one a line, sorted:
# what deploy/Containerfile's runtime stage installs (apt adds their own dependencies).
# Fails if a library belongs to no package.   Usage: deploy/runtime-packages.sh PROGRAM...
set -eu
found="$(mktemp)"
trap 'rm -f "$found"' EXIT
for lib in $(objdump -p "$@" | awk '$1 == "NEEDED" {print $2}' | sort -u); do
  path="$(ldd "$@" | awk -v l="$lib" '$1 == l && $2 == "=>" {print $3; exit}')"
  [ -n "$path" ] || { echo "runtime-packages: the loader does not find $lib" >&2; exit 1; }
  real="$(readlink -f "$path")"
  # usrmerge: dpkg knows a file under the path its package ships, /usr/lib/... or /lib/...
  owner="$(dpkg -S "$real" 2>/dev/null || dpkg -S "${real#/usr}" 2>/dev/null || dpkg -S "$path" 2>/dev/null)" ||
    { echo "runtime-packages: no package holds $lib ($real)" >&2; exit 1; }
  echo "$owner" | head -n 1 | cut -d: -f1 >> "$found"
done
sort -u "$found"
