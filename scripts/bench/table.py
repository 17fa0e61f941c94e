#!/usr/bin/env python
"""Markdown tables (the README's performance table, docs/performance.md) from a JSON
report written by ``ffplanner bench`` / scripts/bench/run_all.py.

    python scripts/bench/table.py scripts/bench/results/bench.json
"""

import json
import sys

from ffplanner.bench import markdown

if len(sys.argv) != 2:
    sys.exit(__doc__)
with open(sys.argv[1]) as fh:
    print(markdown(json.load(fh)))
