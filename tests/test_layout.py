"""The NLP's node and row layout: every unknown and row has one place and one node, and
the blocks' evaluations write every row exactly once."""

import numpy as np
import pytest
from factories import serial_task

from ffplanner.problem.task import load_task
from ffplanner.transcription.layout import BLOCKS, NodeLayout, RowLayout
from ffplanner.transcription.nlp import transcribe


def test_split_join_and_columns_agree():
    L = NodeLayout(N=5, nq=4, nv=3, m=2, nu=2, nggl=1, euclidean=False)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(L.n_store)
    z = L.split(x)
    assert {b: z[b].shape for b in BLOCKS} == {b: (5, s) for b, s in L.store_sizes.items()}
    assert np.array_equal(L.join(**z), x)
    for b in BLOCKS:  # stored indices address the blocks split() returns
        assert np.array_equal(x[L.store_cols(b)], z[b])
    # tangent columns partition 0..n-1, node by node
    cols = np.concatenate([L.cols(b) for b in BLOCKS], axis=1)
    assert np.array_equal(np.sort(cols.ravel()), np.arange(L.n))
    assert np.array_equal(L.var_node[cols], np.repeat(np.arange(5), L.nx).reshape(5, L.nx))


def test_row_layout_nodes():
    R = RowLayout(4)
    R.add("start", "first", 2)
    R.add("dyn", "node", 3)
    R.add("ga", "interval", 2)
    R.add("end", "last", 1)
    assert R.n_eq == 2 + 12 + 6 + 1
    node = R.node
    assert list(node[R.slices["start"]]) == [0, 0]
    assert np.array_equal(node[R.slices["dyn"]], np.repeat(np.arange(4), 3))
    assert np.array_equal(node[R.slices["ga"]], np.repeat(np.arange(3), 2))
    assert node[-1] == 3
    assert R.rows("dyn").shape == (4, 3)
    with pytest.raises(ValueError):
        R.add("x", "somewhere", 1)


@pytest.mark.parametrize("task", ["serial", "robots/parallel_3rpr/task.yaml"])
def test_blocks_write_every_row_once(task):
    t = serial_task() if task == "serial" else load_task(task)
    nlp = transcribe(t.problem, t.transcription)
    slices = sorted(nlp.rows.slices.values(), key=lambda s: s.start)
    assert slices[0].start == 0 and slices[-1].stop == nlp.n_eq
    assert all(a.stop == b.start for a, b in zip(slices, slices[1:], strict=False))
    # c starts as NaN: every row must be written by its block
    rng = np.random.default_rng(1)
    x = rng.standard_normal(nlp.n_store) * 0.1
    c, J = nlp.constraints_and_jacobian(x)
    assert np.all(np.isfinite(c)) and J.shape == (nlp.n_eq, nlp.n)
    # a second data object gives the same values (no state kept elsewhere)
    c2, J2 = nlp.evaluate(x, True, nlp.create_data())
    assert np.array_equal(c, c2) and np.array_equal(J.toarray(), J2.toarray())
    # the Jacobian's rows of each block sit in that block's nodes
    rows, cols = J.nonzero()
    assert np.all(np.abs(nlp.row_node[rows] - nlp.var_node[cols]) <= 1)
