#!/usr/bin/env bash
# Set up .venv and run the main job on the bundled inputs (results under out/):
#   1. simulate the paper's five tests at the paper's stiffnesses;
#   2. identify k_e, k_r1, k_r2 from the bundled synthetic recordings
#      (data/paper-synthetic) from the paper's start (20, 10, 50);
#   3. diagnose a data set with a concealed effect (data/concealed-contact):
#      locate the mismatch, name the missing physics, refit.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e .
for e in A1 B1 A2 B2 A3; do
  .venv/bin/bipanto simulate "$e" --max-displacement 50 --steps 20 --out "out/simulate/$e"
done
.venv/bin/bipanto fit data/paper-synthetic --method least-squares --out out/fit
.venv/bin/bipanto diagnose data/concealed-contact --out out/diagnose
echo "results in out/: simulate/*/force.csv, fit/fit.json, diagnose/report.md"
