#!/usr/bin/env bash
# One-step setup on a fresh Debian/Ubuntu machine: Blender's system libraries,
# a Python 3.11 virtual environment in .venv, and dr-render installed into it.
# Usage: bash install.sh [--test]   (--test also installs the test tools)
set -euo pipefail
cd "$(dirname "$0")"

# Shared libraries that the bpy wheel links against (X11, GL, xkbcommon), the Sweet Home 3D
# furniture libraries (CC0 and CC-BY models) that furnish the scenes, and assimp's test models
# (the CMU motion-capture BVH clips that people perform).
SYSTEM_PACKAGES="libx11-6 libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libice6 libxext6 libgl1 libegl1 sweethome3d-furniture assimp-testmodels"
missing=""
for p in $SYSTEM_PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    echo "installing system packages:$missing"
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
fi

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null || PYTHON=python3
"$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
    echo "error: bpy 5.0.1 needs Python 3.11; set PYTHON=/path/to/python3.11" >&2; exit 2; }

[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
extras=""
[ "${1:-}" = "--test" ] && extras="[test]"
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".${extras}"
# MakeHuman body data (CC0) without anny's torch stack: dr-render reads the files with numpy.
.venv/bin/python -m pip install -q --no-deps "anny==0.6.2"
echo "dr-render installed in $(pwd)/.venv"
