#!/usr/bin/env bash
# Installs the Debian packages the build and tests need. As root it installs
# what is missing; otherwise it names the missing packages and fails.
set -euo pipefail

packages=(
    cmake ninja-build g++ make
    libgtest-dev googletest nlohmann-json3-dev
    gcc-arm-none-eabi libnewlib-arm-none-eabi binutils-arm-none-eabi
    valgrind qemu-system-arm
    # `ciqr sim --gui` headless (tests/python/test_sim_gui.py): a virtual X
    # server, xauth for xvfb-run (only recommended by xvfb), Mesa's GLX and
    # its software renderer for PyBullet's OpenGL window.
    xvfb xauth libgl1-mesa-dri libglx-mesa0
)

missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done

if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
    echo "missing Debian packages: ${missing[*]}" >&2
    echo "install them with: sudo apt-get install --no-install-recommends ${missing[*]}" >&2
    exit 1
fi

echo "installing Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
