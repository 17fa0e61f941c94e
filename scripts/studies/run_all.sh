#!/usr/bin/env bash
# All studies of docs/verification.md, written under $OUT (default runs/studies).
# Extra arguments go to every 'ffplanner sweep' (e.g. --scheduler tcp://host:8786).
set -euo pipefail
cd "$(dirname "$0")/../.."
export OUT=${OUT:-runs/studies}
python scripts/studies/fig8_stable_inversion.py --out "$OUT/fig8_stable_inversion"
scripts/studies/fig8_formulations.sh "$@"
scripts/studies/fig9_rho_inf.sh "$@"
scripts/studies/fig10_spring_damper.sh "$@"
scripts/studies/fig10_undamped_threshold.sh "$@"
scripts/studies/fig11_time_step.sh "$@"
scripts/studies/fig11_time_step_stabilized.sh "$@"
python scripts/studies/grid_convergence.py --out "$OUT/grid_convergence"
