#!/bin/sh
# `make setup`, idempotent: the Debian packages (FreeCAD, an OpenCL driver, and Xvfb for the
# GUI tests), the engine's .venv (MetamoldWorkbench/engine_env.py, the same script as the
# preference page's button, with the test and Dask packages), and the workbench in FreeCAD's
# user Mod folder. Works on Debian 12 (FreeCAD 0.20.2, Python 3.11) and Debian 13 (FreeCAD
# 1.0, Python 3.13). It removes nothing but the .venv it made itself.
set -eu
cd "$(dirname "$0")/.."
ROOT=$(pwd -P)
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

# The engine's environment, from Debian's python (the one FreeCAD embeds), with the tested
# versions of requirements/lock-py3.X.txt; made again when the requirements or the lock change.
/usr/bin/python3 MetamoldWorkbench/engine_env.py --python /usr/bin/python3 --extras dask,test

# The workbench in FreeCAD's user Mod folder: a link to this checkout, unless this checkout
# already is that folder (an Addon Manager clone) or another install is there.
moddir=""
for fc in freecadcmd FreeCADCmd freecadcmd-python3; do
  if command -v "$fc" >/dev/null 2>&1; then
    tmp=$(mktemp)
    printf 'import FreeCAD\nprint("USERDIR=" + FreeCAD.getUserAppDataDir())\n' > "$tmp"
    moddir=$("$fc" "$tmp" 2>/dev/null | sed -n 's/^USERDIR=//p' | head -n 1)
    rm -f "$tmp"
    break
  fi
done
[ -n "$moddir" ] || moddir="$HOME/.local/share/FreeCAD/"
link="${moddir%/}/Mod/MetamoldWorkbench"
mkdir -p "$(dirname "$link")"
if [ -e "$link" ] && [ "$(cd "$link" && pwd -P)" = "$ROOT" ]; then
  :   # this checkout is the installed workbench (a link to it, or the Addon Manager's clone)
elif [ -L "$link" ]; then
  # a link to another checkout: point it here (removing a link removes no files)
  rm -f "$link"
  ln -s "$ROOT" "$link"
  echo "setup: linked $link -> $ROOT (it pointed elsewhere)"
elif [ -e "$link" ]; then
  echo "setup: $link is another install of the workbench (a folder of its own); it is left" \
       "as it is, and FreeCAD loads that one. Move it away and run 'make setup' again to use" \
       "this checkout in FreeCAD."
else
  ln -s "$ROOT" "$link"
  echo "setup: linked $link -> $ROOT"
fi
