#!/usr/bin/env bash
# The whole test suite: installs what it needs, then the ruff gate, then pytest
# (both Blender lanes included: bpy 5.0 in-process, Debian's blender 3.4 as `blender -b`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --blender
.venv/bin/ruff format --check .
.venv/bin/ruff check .
exec .venv/bin/python -m pytest "$@"
