#!/usr/bin/env bash
# All studies of docs/verification.md, written under $OUT (default runs/studies).
set -euo pipefail
cd "$(dirname "$0")"
python fig8_stable_inversion.py
./fig9_rho_inf.sh "$@"
./fig10_spring_damper.sh "$@"
./fig10_undamped_threshold.sh "$@"
./fig11_time_step.sh "$@"
python grid_convergence.py
