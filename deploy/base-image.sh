#!/usr/bin/env bash
# Makes the base image deploy/Containerfile builds FROM: a minimal Debian bookworm made with
# debootstrap and imported into podman's storage, for machines that reach Debian's mirror but
# no image registry. Skips the work when the image is already there (--force rebuilds it).
#
#   deploy/base-image.sh [--force] [IMAGE]     # IMAGE: localhost/penumbra-base:bookworm
#
# Where a registry is reachable, `--build-arg BASE=docker.io/library/debian:bookworm-slim`
# does the same job and this script is not needed. Needs root, debootstrap and podman.
set -euo pipefail

force=0
if [ "${1:-}" = "--force" ]; then force=1; shift; fi
image="${1:-${PENUMBRA_BASE_IMAGE:-localhost/penumbra-base:bookworm}}"
mirror="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"

if [ "$force" = 0 ] && podman image exists "$image"; then
  echo "base-image: $image already in podman storage"
  exit 0
fi

start=$(date +%s)
root="$(mktemp -d /var/tmp/penumbra-base.XXXXXX)"
trap 'rm -rf "$root"' EXIT
echo "base-image: debootstrap --variant=minbase bookworm $root $mirror"
debootstrap --variant=minbase bookworm "$root" "$mirror" > "$root.log" 2>&1 || {
  tail -n 30 "$root.log" >&2
  rm -f "$root.log"
  exit 1
}
rm -f "$root.log"
# What debootstrap leaves that an image does not need: package lists, caches, logs.
rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin "$root"/var/cache/apt/archives/*.deb \
  "$root"/var/log/*.log "$root"/usr/share/doc/* "$root"/usr/share/man/* "$root"/usr/share/info/*
# The image's apt: the mirror debootstrap used, with bookworm's updates and security fixes.
security="${DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}"
printf 'deb %s bookworm main\ndeb %s bookworm-updates main\ndeb %s bookworm-security main\n' \
  "$mirror" "$mirror" "$security" > "$root/etc/apt/sources.list"
tar --numeric-owner -C "$root" -c . |
  podman import --change 'CMD ["/bin/bash"]' --change 'ENV LANG=C.UTF-8' - "$image" > /dev/null
echo "base-image: $image imported in $(($(date +%s) - start)) s ($(podman image inspect --format '{{.Size}}' "$image" | awk '{printf "%.0f MB", $1/1e6}'))"
