#!/usr/bin/env bash
# Makes localhost/debian:bookworm without any registry: debootstrap a minimal bookworm from the apt
# mirror this machine already uses, then import it into podman (or docker). Build with it:
#   bash deploy/make_base_image.sh
#   podman build --pull=never --build-arg BASE=localhost/debian:bookworm -f deploy/Dockerfile -t sparseplan .
# Needs: debootstrap, podman (or docker), root.
set -euo pipefail
ENGINE="${ENGINE:-$(command -v podman || command -v docker)}"
[ -n "$ENGINE" ] || { echo "make_base_image: neither podman nor docker found" >&2; exit 1; }
command -v debootstrap >/dev/null || { echo "make_base_image: install debootstrap first" >&2; exit 1; }
# The first Debian mirror of the enabled apt sources (deb822 *.sources or one-line *.list files).
MIRROR="$({ cat /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list 2>/dev/null || true; } \
          | grep -oE '^(URIs:|deb) +https?://[^ ]+' | awk '{print $2}' | grep -E '/debian/?$' | head -1 || true)"
[ -n "$MIRROR" ] || { echo "make_base_image: no apt mirror found in /etc/apt/sources*" >&2; exit 1; }
ROOT="$(mktemp -d)"
trap 'rm -rf "$ROOT"' EXIT
echo "make_base_image: debootstrap bookworm from $MIRROR"
debootstrap --variant=minbase bookworm "$ROOT" "$MIRROR"
# Keep the same mirror inside the image, so builds reach it too.
echo "deb $MIRROR bookworm main" > "$ROOT/etc/apt/sources.list"
tar -C "$ROOT" -c . | "$ENGINE" import - localhost/debian:bookworm
echo "make_base_image: localhost/debian:bookworm ready"
