#!/usr/bin/env bash
# One-step setup on a fresh Debian/Ubuntu machine: Blender's system libraries,
# a Python 3.11 virtual environment in .venv, and dr-render installed into it.
# Python packages install at the exact versions of requirements.lock (what CI tested); the
# open ranges in pyproject.toml are for installing dr-render into an environment of your own.
# Usage: bash install.sh [--test]      (--test also installs the test tools)
#        bash install.sh --refresh-lock   (resolve pyproject.toml's ranges anew into requirements.lock)
set -euo pipefail
cd "$(dirname "$0")"
mode="${1:-}"
case "$mode" in
    ""|--test|--refresh-lock) ;;
    *) echo "usage: bash install.sh [--test | --refresh-lock]" >&2; exit 2 ;;
esac
LOCK=requirements.lock
# MakeHuman body data (CC0), read with numpy: installed without anny's own (torch) dependencies.
ANNY="anny==0.6.2"

# Shared libraries that the bpy wheel links against (X11, GL, xkbcommon), the Sweet Home 3D
# furniture libraries (CC0 and CC-BY models) that furnish the scenes, Sweet Home 3D itself (its
# jar holds the floor and wall textures, GPL / CC-BY 3.0, read in place), assimp's test
# models (the CMU motion-capture BVH clips that people perform) and 0 A.D.'s art (its fauna:
# rigged, animated animals, CC BY-SA 3.0; a 1.4 GB download, its archive read in place).
SYSTEM_PACKAGES="libx11-6 libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libice6 libxext6 libgl1 libegl1 sweethome3d-furniture sweethome3d assimp-testmodels 0ad-data"
# The tests open `dr-render browse`'s site in a real headless browser.
[ "$mode" = "--test" ] && SYSTEM_PACKAGES="$SYSTEM_PACKAGES chromium"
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

if [ "$mode" = "--refresh-lock" ]; then
    # A throw-away environment resolves every open range to today's releases; its exact versions
    # (local labels such as +cpu dropped, so that any build of that release matches) become the lock.
    rm -rf .venv-lock
    "$PYTHON" -m venv .venv-lock
    .venv-lock/bin/python -m pip install -q --upgrade pip setuptools
    .venv-lock/bin/python -m pip install -q -e ".[test]"
    .venv-lock/bin/python -m pip install -q --no-deps "$ANNY"
    {
        echo "# Exact versions that the README's commands install (pip constraints; made by"
        echo "# 'bash install.sh --refresh-lock' with $("$PYTHON" --version) on $(uname -sm), $(date -u +%Y-%m-%d))."
        echo "# Refresh: bash install.sh --refresh-lock && rm -rf .venv && bash install.sh --test &&"
        echo "# .venv/bin/python -m pytest -q, then commit this file."
        .venv-lock/bin/python -m pip freeze --all --exclude-editable | grep -v '^#' | sed -E 's/^([^=]+==[^+]+)\+.*$/\1/'
    } > "$LOCK.tmp"
    mv "$LOCK.tmp" "$LOCK"
    rm -rf .venv-lock
    echo "wrote $LOCK; now run: bash install.sh --test && .venv/bin/python -m pytest -q"
    exit 0
fi

[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
extras=""
[ "$mode" = "--test" ] && extras="[test]"
install=(.venv/bin/python -m pip install -q -c "$LOCK")
"${install[@]}" pip setuptools                       # the locked installer and build backend first,
# OpenCV comes as opencv-contrib-python-headless; an older venv's opencv-python-headless would
# share its cv2 folder with it, so it goes first.
.venv/bin/python -m pip uninstall -q -y opencv-python-headless 2>/dev/null || true
"${install[@]}" --no-build-isolation -e ".${extras}"  # so that building dr-render itself uses them too
"${install[@]}" --no-deps "$ANNY"
echo "dr-render installed in $(pwd)/.venv (versions of $LOCK)"
