#!/usr/bin/env bash
# The main job: installs the core, renders the bundled sample room with Algorithm A and B (n = 4),
# and writes out/room_A.png, out/room_B4.png and their statistics.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
.venv/bin/python -m raytree_core render blend_samples/room.json --algorithm A \
  --out out/room_A.png --stats out/room_A.json
echo "wrote out/room_A.png and out/room_A.json" >&2
