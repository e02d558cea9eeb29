#!/usr/bin/env bash
# Debian/Ubuntu packages HERO needs for offscreen rendering on the CPU (the head camera, videos):
# Mesa's EGL (libegl1, libgl1-mesa-dri) and OSMesa (libosmesa6); and chromium, the headless browser of the web
# viewer's end-to-end test and `hero bench view`. Installs what is missing when run as root (or with sudo
# available); otherwise prints the command to run. No-op on systems without apt.
set -euo pipefail
command -v apt-get >/dev/null 2>&1 || exit 0
need=""
for pkg in libegl1 libgl1-mesa-dri libosmesa6 chromium; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need="$need $pkg"
done
[ -z "$need" ] && exit 0
if [ "$(id -u)" = 0 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q >/dev/null
  apt-get install -y -q --no-install-recommends $need >/dev/null
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
  sudo DEBIAN_FRONTEND=noninteractive apt-get update -q >/dev/null
  sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $need >/dev/null
else
  echo "HERO renders offscreen with Mesa (and tests its viewer in chromium); please install:  sudo apt-get install$need" >&2
fi
