#!/usr/bin/env bash
# System libraries for rendering on the CPU: SAPIEN needs Mesa >= 24.3 (lavapipe with
# VK_KHR_external_semaphore_fd); Debian 12 ships 22.x, so take Mesa from bookworm-backports.
# Idempotent and best-effort: physics, training and most tests need no render device, so a
# machine where this fails still runs; render tests then report the missing device.
set -u
stamp=".venv/.system-libs-ok"
[ -f "$stamp" ] && exit 0
if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" != 0 ]; then
  echo "setup_system: no apt-get or not root; skipping Mesa/Vulkan (rendering will be unavailable)"; exit 0
fi
. /etc/os-release 2>/dev/null || true
if [ "${VERSION_CODENAME:-}" = "bookworm" ] && ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
  echo "deb http://deb.debian.org/debian bookworm-backports main" > /etc/apt/sources.list.d/bookworm-backports.list
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null 2>&1 || { echo "setup_system: apt-get update failed; skipping"; exit 0; }
target=()
[ "${VERSION_CODENAME:-}" = "bookworm" ] && target=(-t bookworm-backports)
if apt-get install -y -qq "${target[@]}" mesa-vulkan-drivers libvulkan1 vulkan-tools >/dev/null 2>&1; then
  mkdir -p .venv && touch "$stamp"
  echo "setup_system: Mesa $(dpkg-query -W -f='${Version}' mesa-vulkan-drivers) installed"
else
  echo "setup_system: could not install Mesa/Vulkan; rendering will be unavailable"
fi
exit 0
