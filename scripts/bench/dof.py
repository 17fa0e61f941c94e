#!/usr/bin/env python
"""DOF scaling: the generated flexible link (ffplanner.model.flexible) with n = 2 … 32 segments
at N = 100; time per SQP iteration vs DOF and its fitted exponent.

    python scripts/bench/dof.py [--segments 2,4,8,16,32] [--repeats 5] [--out FILE]
"""

import argparse
import json
import sys

from ffplanner.bench import dof_scaling, markdown

ap = argparse.ArgumentParser()
ap.add_argument("--segments", default="2,4,8,16,32")
ap.add_argument("--nodes", type=int, default=100)
ap.add_argument("--repeats", type=int, default=5)
ap.add_argument("--out")
a = ap.parse_args()
rep = {
    "dof": dof_scaling(
        tuple(int(x) for x in a.segments.split(",")),
        a.nodes,
        a.repeats,
        progress=lambda m: print(m, file=sys.stderr),
    )
}
if a.out:
    with open(a.out, "w") as fh:
        json.dump(rep, fh, indent=2, default=str)
print(markdown(rep))
