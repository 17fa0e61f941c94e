"""ffplanner's benchmarks: ffplanner against its peers on the serial task and its own
scaling studies. Scripts run from a checkout (``python3 -m benchmarks``), not part of
the installed package: the peers need solvers ffplanner does not (the ``bench`` and
``acados`` extras). Speed is measured here, never by timed unit tests.

- :mod:`benchmarks.peers`: the solvers behind one interface (ffplanner, acados,
  CasADi + IPOPT by hand, ffplanner's NLP in IPOPT) and their registry;
- :mod:`benchmarks.compare`: the interleaved side-by-side runs and their ratios;
- :mod:`benchmarks.scaling`: horizon and DOF scaling of ffplanner;
- :mod:`benchmarks.report`, :mod:`benchmarks.docs_writer`: the tables and
  docs/performance.md;
- :mod:`benchmarks.run`: the command line.
"""
