#!/bin/sh
# One-time set-up, idempotent: Debian packages, the engine's .venv, the workbench link.
# Works on Debian 12 (FreeCAD 0.20.2, Python 3.11) and Debian 13 (FreeCAD 1.0, Python 3.13).
set -eu
cd "$(dirname "$0")/.."
ROOT=$(pwd)
SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"

need=""
for p in freecad-python3 pocl-opencl-icd ocl-icd-libopencl1 xvfb xauth python3-venv; do
  dpkg -s "$p" >/dev/null 2>&1 || need="$need $p"
done
if [ -n "$need" ]; then
  echo "setup: installing Debian packages:$need"
  $SUDO apt-get update -q
  # Debian 13 may name the FreeCAD Python package differently; fall back to 'freecad'.
  if ! DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q $need; then
    alt=$(echo "$need" | sed 's/freecad-python3/freecad/')
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q $alt
  fi
fi

# The engine's environment: made with Debian's python so it can also import FreeCAD.
stamp=.venv/.requirements.sha256
want=$( (cat requirements.txt; /usr/bin/python3 --version) | sha256sum | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: creating .venv from /usr/bin/python3 and installing requirements.txt"
  rm -rf .venv
  /usr/bin/python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r requirements.txt
  echo "$want" > "$stamp"
fi

# The workbench: a link of this repository in FreeCAD's user Mod folder (as the Addon Manager).
moddir=""
for fc in freecadcmd FreeCADCmd freecadcmd-python3; do
  if command -v "$fc" >/dev/null 2>&1; then
    printf 'import FreeCAD\nprint("USERDIR=" + FreeCAD.getUserAppDataDir())\n' > /tmp/metamold-userdir.py
    moddir=$("$fc" /tmp/metamold-userdir.py 2>/dev/null | sed -n 's/^USERDIR=//p' | head -n 1)
    break
  fi
done
[ -n "$moddir" ] || moddir="$HOME/.local/share/FreeCAD/"
mkdir -p "${moddir}Mod"
link="${moddir}Mod/MetamoldWorkbench"
if [ "$(readlink "$link" 2>/dev/null)" != "$ROOT" ]; then
  rm -rf "$link"
  ln -s "$ROOT" "$link"
  echo "setup: linked $link -> $ROOT"
fi
