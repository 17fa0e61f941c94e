"""The compiled generalized-α residuals (``native.ga_residual``) against the numpy
expressions of :meth:`SchemeRows.ga_residual`: the same bits, on uniform and non-uniform
grids, with the GGL correction and without."""

from __future__ import annotations

import numpy as np
import pytest
from factories import SERIAL_TASK, given_grid_task

from ffplanner import native
from ffplanner.planner import build, formulate

pytestmark = pytest.mark.skipif(not native.available(), reason="the compiled kernels are not built")

ROBOTS = SERIAL_TASK.parents[1]


def _nlp(path, stabilized=False, nonuniform=False):
    task = given_grid_task(path)
    if stabilized:
        task = task.override(stabilized=True)
    problem = formulate(task.problem, task.formulation)
    if nonuniform:
        t = problem.reference.horizon.times
        rng = np.random.default_rng(3)
        inner = np.sort(t[0] + (t[-1] - t[0]) * rng.uniform(size=len(t) - 2))
        problem = problem.with_grid(np.concatenate([[t[0]], inner, [t[-1]]]))
    return build(problem, task.transcription)


@pytest.mark.parametrize(
    "path, stabilized, nonuniform",
    [
        (SERIAL_TASK, False, False),
        (SERIAL_TASK, False, True),
        (ROBOTS / "chain7_elastic" / "task.yaml", False, True),
        (ROBOTS / "fourbar" / "task.yaml", True, False),
    ],
)
def test_compiled_residuals_are_numpys_to_the_bit(path, stabilized, nonuniform):
    nlp = _nlp(path, stabilized, nonuniform)
    rows = nlp.scheme_rows
    assert rows.compiled  # the path under test
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = rng.standard_normal(nlp.n_store)
        z = nlp.split(x)
        ggl = nlp.servo.ggl(z, nlp.data)
        assert (ggl is not None) == stabilized
        c = np.zeros(nlp.n_eq)
        rows.residual(z, nlp.data, c, ggl, x)  # compiled
        want = rows.ga_residual(z, ggl).ravel()  # numpy
        got = c[nlp.row["ga"]]
        assert np.array_equal(got, want), np.abs(got - want).max()


def test_compiled_residuals_check_their_arrays():
    nlp = _nlp(SERIAL_TASK)
    rows = nlp.scheme_rows
    X = np.zeros((nlp.N, nlp.layout.nxs))
    out = np.zeros((nlp.N - 1) * 3 * nlp.nv)
    with pytest.raises(ValueError, match="ga_residual"):
        native.ga_residual(X, nlp.nv, rows.offsets, rows.coefficients[:-1], 0.5, 0.5, out)
    with pytest.raises(ValueError, match="ga_residual"):
        native.ga_residual(X, nlp.nv, rows.offsets, rows.coefficients, 0.5, 0.5, out[:-1])
