#!/usr/bin/env bash
# runtime-packages.sh BINARY…: the Debian packages that own the shared libraries the binaries
# load, one per line, sorted.  The Containerfile's runtime stage installs exactly these (with
# apt), so the slim image carries what the build linked and nothing of the toolchain.
# Fails when a library belongs to no package (a library built into /usr/local would be lost).
set -euo pipefail
(($# > 0)) || { echo "usage: runtime-packages.sh BINARY..." >&2; exit 2; }
mapfile -t libs < <(ldd "$@" | awk '/=> \// { print $3 }' | sort -u)
((${#libs[@]} > 0)) || { echo "runtime-packages: ldd found no libraries in $*" >&2; exit 1; }

# Debian 12 is merged-/usr: dpkg may know a file as /lib/… or /usr/lib/…, by its soname link
# or by its target.  One dpkg-query for every spelling of every library (it is slow per call).
candidates=()
for lib in "${libs[@]}"; do
  real=$(readlink -f "$lib")
  candidates+=("$lib" "$real" "${lib#/usr}" "${real#/usr}" "/usr${lib#/usr}" "/usr${real#/usr}")
done
owners=$(dpkg-query -S "${candidates[@]}" 2>/dev/null || true)   # "pkg[:arch][, pkg…]: /path"

for lib in "${libs[@]}"; do
  real=$(readlink -f "$lib")
  found=""
  for c in "$lib" "$real" "${lib#/usr}" "${real#/usr}" "/usr${lib#/usr}" "/usr${real#/usr}"; do
    found=$(awk -v p="$c" 'index($0, ": " p) && substr($0, length($0) - length(p) + 1) == p { print; exit }' <<<"$owners")
    [[ -n "$found" ]] && break
  done
  if [[ -z "$found" ]]; then
    echo "runtime-packages: no Debian package owns $lib ($real)" >&2
    exit 1
  fi
  # "libgrpc++1.51:amd64: /usr/lib/…" → libgrpc++1.51
  pkg=${found%%: /*}
  pkg=${pkg%%,*}
  echo "${pkg%%:*}"
done | sort -u
