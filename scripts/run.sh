#!/usr/bin/env bash
# Set up .venv and run the main job on the bundled inputs: the paper's five
# experiments at the paper's stiffnesses; outputs under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q -e .
for e in A1 B1 A2 B2 A3; do
  .venv/bin/bipanto simulate "$e" --max-displacement 50 --steps 20 --out "out/$e"
done
