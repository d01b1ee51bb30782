#!/usr/bin/env bash
# The main job: installs the core (a virtual environment in .venv), renders the bundled sample
# room with Algorithm A and with Algorithm B (n = 4), and writes out/room_A.png,
# out/room_B4.png and their statistics (out/room_A.json, out/room_B4.json).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
.venv/bin/python -m raytree_core render blend_samples/room.json --algorithm A \
  --out out/room_A.png --stats out/room_A.json
.venv/bin/python -m raytree_core render blend_samples/room.json --algorithm B --mesh 4 \
  --out out/room_B4.png --stats out/room_B4.json
.venv/bin/python - <<'PY'
import json
a, b = (json.load(open(f"out/room_{k}.json")) for k in ("A", "B4"))
for name, s in (("A", a), ("B n=4", b)):
    print(f"{name:6s} {s['rays']['total']:8d} rays  {s['seconds']['total']:6.2f} s")
PY
echo "wrote out/room_A.png, out/room_B4.png and their stats (out/room_*.json)" >&2
