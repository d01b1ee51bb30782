#!/usr/bin/env bash
# Installs what RayTree needs into ./.venv (and, with --blender, Debian's Blender 3.4 and the
# bpy 5.0 module). Idempotent: a second run only checks. Used by the README's two commands.
set -euo pipefail
cd "$(dirname "$0")/.."

want_blender=0
[ "${1:-}" = "--blender" ] && want_blender=1

PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $PY" >&2
  "$PY" -m venv .venv
fi
stamp=.venv/.raytree-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  # compat mode: a plain .pth with the repo root, robust to packages added after install.
  # setuptools warns that the mode is transitional on every install: the log keeps it, and is
  # shown only if the install fails.
  if ! .venv/bin/python -m pip install -q -e ".[dev]" --config-settings editable_mode=compat \
      > .venv/pip-install.log 2>&1; then
    cat .venv/pip-install.log >&2
    echo "setup: pip install failed (log: .venv/pip-install.log)" >&2
    exit 1
  fi
  touch "$stamp"
fi

if [ "$want_blender" = 1 ]; then
  # Blender 5.0 as a Python module (PyPI wheel for CPython 3.11).
  if ! .venv/bin/python -c "import bpy" >/dev/null 2>&1; then
    echo "setup: installing bpy==5.0.1 (Blender 5.0 as a module)" >&2
    .venv/bin/python -m pip install -q bpy==5.0.1
  fi
  # Debian's Blender 3.4 for the `blender -b` lane, and Xvfb for the interface screenshot.
  need=()
  command -v blender >/dev/null 2>&1 || need+=(blender)
  dpkg -s python3-numpy >/dev/null 2>&1 || need+=(python3-numpy)
  command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb)
  if [ ${#need[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" = 0 ] || sudo="sudo"
    echo "setup: apt-get install ${need[*]}" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
  fi
fi
