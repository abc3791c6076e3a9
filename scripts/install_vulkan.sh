#!/usr/bin/env bash
# Install a Vulkan driver that SAPIEN accepts on a machine without a GPU driver.
#
# SAPIEN renders on the CPU through Mesa's lavapipe, which must be Mesa >= 24.3
# (Debian 12's own Mesa 22.3 fails with "Failed to find a supported physical device").
# Debian 13 ships Mesa 25.x; on Debian 12 we enable bookworm-backports, deriving the
# entry from the system's own apt source (never writing a registry host name here).
# Idempotent: does nothing when a suitable driver is already installed.
set -euo pipefail

MIN_MESA="24.3"

mesa_version() {
  dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^[0-9]+://; s/[-+~].*$//'
}

version_ge() {  # version_ge A B: A >= B
  [ "$(printf '%s\n%s\n' "$2" "$1" | sort -V | head -n1)" = "$2" ]
}

have_good_driver() {
  local v
  v=$(mesa_version)
  [ -n "$v" ] && version_ge "$v" "$MIN_MESA" && ldconfig -p | grep -q 'libvulkan.so.1'
}

if [ -e /dev/nvidia0 ] || ls /usr/share/vulkan/icd.d/nvidia_icd.json >/dev/null 2>&1; then
  echo "[vulkan] an NVIDIA driver is present; leaving Vulkan as it is"
  exit 0
fi
if have_good_driver; then
  echo "[vulkan] mesa-vulkan-drivers $(mesa_version) (lavapipe) already installed"
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "[vulkan] no apt-get: install Mesa >= $MIN_MESA (lavapipe) and libvulkan1 by hand" >&2
  exit 1
fi
if [ "$(id -u)" != 0 ]; then
  echo "[vulkan] need root to install mesa-vulkan-drivers >= $MIN_MESA; rerun 'make setup' as root" >&2
  exit 1
fi

. /etc/os-release
codename="${VERSION_CODENAME:-}"
target=()
export DEBIAN_FRONTEND=noninteractive
if [ "${ID:-}" = debian ] && [ "$codename" = bookworm ]; then
  list=/etc/apt/sources.list.d/motif-rl-backports.sources
  if [ ! -f "$list" ]; then
    # Derive the backports entry from the system's existing deb822 or one-line source.
    uris="" signed=""
    if [ -f /etc/apt/sources.list.d/debian.sources ]; then
      stanza=$(awk -v RS= '/Suites:[^\n]*bookworm( |$|\n)/ && !/security/ {print; exit}' /etc/apt/sources.list.d/debian.sources)
      uris=$(printf '%s\n' "$stanza" | sed -n 's/^URIs:[[:space:]]*//p' | head -n1)
      signed=$(printf '%s\n' "$stanza" | sed -n 's/^Signed-By:[[:space:]]*//p' | head -n1)
    fi
    if [ -z "$uris" ] && [ -f /etc/apt/sources.list ]; then
      uris=$(awk '$1=="deb" && $3=="bookworm" {for(i=2;i<=NF;i++) if ($i ~ /:\/\//) {print $i; exit}}' /etc/apt/sources.list)
    fi
    if [ -z "$uris" ]; then
      echo "[vulkan] could not find a bookworm apt source to derive bookworm-backports from" >&2
      exit 1
    fi
    {
      echo "Types: deb"
      echo "URIs: $uris"
      echo "Suites: bookworm-backports"
      echo "Components: main"
      [ -n "$signed" ] && echo "Signed-By: $signed"
    } > "$list"
    echo "[vulkan] added $list (derived from the system's bookworm source)"
  fi
  target=(-t bookworm-backports)
fi
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${target[@]}" mesa-vulkan-drivers libvulkan1 >/dev/null
if ! have_good_driver; then
  echo "[vulkan] installed mesa-vulkan-drivers $(mesa_version), but SAPIEN needs >= $MIN_MESA" >&2
  exit 1
fi
echo "[vulkan] installed mesa-vulkan-drivers $(mesa_version) (lavapipe)"
