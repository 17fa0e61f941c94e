#!/usr/bin/env python
"""All benchmarks (= ``ffplanner bench --out runs/bench``): serial task with both peers
at N = 100 (5 repeats) and N = 400, 1600 (3 repeats), horizon scaling N = 100 … 6400,
DOF scaling n = 2 … 32. Writes bench.json + bench.md (the tables of docs/performance.md)."""

import sys

from ffplanner.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *(sys.argv[1:] or ["--out", "runs/bench"])]))
