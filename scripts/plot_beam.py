#!/usr/bin/env python
"""Write the deformed-beam figure of a run of a generated flexible link
(ffplanner.model.flexible): snapshots of the beam and its deflection w(s, t).

    python scripts/plot_beam.py RUN_DIR [--out FILE]   (default RUN_DIR/beam.png)
"""

import argparse
import sys
from pathlib import Path

from ffplanner.analysis.replay import system_for_run
from ffplanner.errors import FFPlannerError
from ffplanner.viz.beam_plot import plot_beam

ap = argparse.ArgumentParser()
ap.add_argument("run")
ap.add_argument("--task", help="task file of the run (default: recorded in the run)")
ap.add_argument("--out", help="PNG file (default RUN_DIR/beam.png)")
a = ap.parse_args()
try:
    result, system, _ = system_for_run(a.run, task=a.task)
    print(plot_beam(result, system, a.out or Path(a.run) / "beam.png"))
except FFPlannerError as exc:
    print(f"error: {exc}", file=sys.stderr)
    sys.exit(2)
