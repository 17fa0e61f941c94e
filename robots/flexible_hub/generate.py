#!/usr/bin/env python
"""Write the single flexible link on a rotary hub (robot.urdf, system.yaml, task.yaml) into
this folder with ffplanner.model.flexible; the parameters are explained in README.md.

    python robots/flexible_hub/generate.py [--segments 16] [--out FOLDER]
"""

import argparse
from pathlib import Path

from ffplanner.model.flexible import write_flexible_link

# beam L = 1 m, m = 1 kg, EI = 10 N m^2 (the generator's defaults), hub inertia 0.1 kg m^2,
# 1 % modal damping of the first mode; the tip's arc moves 0.4 m (about 23 degrees)
PARAMS = dict(
    name="flexible_hub",
    base="hub",
    hub_inertia=0.1,
    damping_ratio=0.01,
    stroke=0.4,
    pre=0.5,
    motion=1.0,
    post=0.5,
    nodes=100,
)

ap = argparse.ArgumentParser()
ap.add_argument("--segments", type=int, default=16)
ap.add_argument("--out", default=str(Path(__file__).resolve().parent))
a = ap.parse_args()
print(write_flexible_link(a.out, a.segments, **PARAMS))
