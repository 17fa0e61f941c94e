"""The compiled band LU (ffplanner/native, ffplanner/solvers/band_lu.py) against LAPACK's
``dgbtrf`` / ``dgbtrs`` and dense solves, on seeded random band matrices with zeros inside
the band (as the QPs' bases have), narrow and wide, square systems of one and several
right-hand sides, plain and transposed. (tests/test_native.py checks that the install
built the extension.)"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from factories import ROOT, given_grid_task

import ffplanner
from ffplanner import native
from ffplanner.solvers import band_lu


def _band(n: int, kl: int, ku: int, density: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random band matrix (dense (n, n) and LAPACK's band storage), a fraction
    ``density`` of the band nonzero, a dominant-free diagonal (pivoting happens)."""
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    for i in range(n):
        lo, hi = max(0, i - kl), min(n, i + ku + 1)
        vals = rng.standard_normal(hi - lo) * (rng.random(hi - lo) < density)
        A[i, lo:hi] = vals
    A[np.arange(n), np.arange(n)] += 0.1 * rng.standard_normal(n)  # nonsingular in practice
    ab = np.zeros((2 * kl + ku + 1, n), order="F")
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            ab[kl + ku + i - j, j] = A[i, j]
    return A, ab


CASES = [(60, 3, 5, 0.3), (400, 16, 22, 0.2), (300, 31, 12, 0.5)]


@pytest.mark.parametrize(("n", "kl", "ku", "density"), CASES)
def test_the_compiled_factors_are_lapacks(n, kl, ku, density):
    A, ab = _band(n, kl, ku, density, seed=n + kl)
    lub, piv_l, info = sla.lapack.dgbtrf(ab.copy(order="F"), kl, ku)
    assert info == 0
    mine = ab.copy(order="F")
    piv = np.empty(n, dtype=np.int64)
    ext = np.empty(2 * n, dtype=np.int64)
    assert native.band_lu(mine, kl, ku, piv, ext) == 0
    assert np.array_equal(piv, piv_l)  # the same pivot rows
    scale = np.abs(lub).max()
    assert np.abs(mine - lub).max() <= 1e-12 * scale
    # the extents cover every nonzero of the factors
    kv = kl + ku
    for j in range(n):
        assert not np.any(mine[kv + 1 + ext[2 * j] :, j])
        first_u = ext[2 * j + 1]
        assert not np.any(mine[max(0, kv - j) : kv - (j - first_u), j])


@pytest.mark.parametrize("trans", [False, True])
@pytest.mark.parametrize("k", [1, 2, 9])
def test_the_compiled_solves_agree_with_a_dense_solve(trans, k):
    n, kl, ku = 500, 16, 22
    A, ab = _band(n, kl, ku, 0.2, seed=k)
    lu = band_lu.BandFactorizer(kl, ku).factor(ab)
    assert lu is not None and lu.ext is not None  # the compiled kernel factorized it
    rng = np.random.default_rng(7)
    rhs = rng.standard_normal((n, k)) if k > 1 else rng.standard_normal(n)
    x = lu.solve(rhs.copy(), trans)
    M = A.T if trans else A
    assert x.shape == rhs.shape
    assert np.allclose(x, np.linalg.solve(M, rhs), rtol=1e-9, atol=1e-9 * np.abs(x).max())


def test_wide_bands_go_to_lapack_when_the_factors_fill_the_band():
    n, kl, ku = 300, band_lu.BLOCKED + 8, 40
    A, ab = _band(n, kl, ku, 0.5, seed=3)
    lus = band_lu.BandFactorizer(kl, ku)
    first = lus.factor(ab.copy(order="F"))
    assert first is not None and first.ext is not None  # tried first
    assert first.work_fraction() > band_lu.WORK_FRACTION
    second = lus.factor(ab.copy(order="F"))
    assert second is not None and second.ext is None  # LAPACK's from then on
    rhs = np.random.default_rng(1).standard_normal((n, 3))
    kkt = band_lu.BandFactorizer(kl, ku, wide=False).factor(ab.copy(order="F"))
    assert kkt is not None and kkt.ext is None  # the KKT LU's wide bands: LAPACK's
    for lu in (first, second, kkt):
        assert np.allclose(A @ lu.solve(rhs.copy()), rhs, atol=1e-9)
        assert np.allclose(A.T @ lu.solve(rhs.copy(), True), rhs, atol=1e-9)


def test_wide_bands_stay_compiled_while_the_factors_stay_sparse():
    # nonzeros within 4 of the diagonal in a band declared 40 wide (as the flexible
    # link's bases: their factors fill a quarter of the band)
    n, kl, ku = 300, band_lu.BLOCKED + 8, 40
    A, ab = _band(n, 4, 4, 1.0, seed=4)
    wide = np.zeros((2 * kl + ku + 1, n), order="F")
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            wide[kl + ku + i - j, j] = A[i, j]
    lus = band_lu.BandFactorizer(kl, ku)
    for _ in range(2):
        lu = lus.factor(wide.copy(order="F"))
        assert lu is not None and lu.ext is not None
        assert lu.work_fraction() < band_lu.WORK_FRACTION
    rhs = np.random.default_rng(2).standard_normal(n)
    assert np.allclose(A @ lu.solve(rhs.copy()), rhs, atol=1e-9)


def test_a_singular_band_is_reported():
    n, kl, ku = 50, 2, 3
    _, ab = _band(n, kl, ku, 1.0, seed=5)
    ab[:, 20] = 0.0  # column 20 is zero: no pivot there
    piv = np.empty(n, dtype=np.int64)
    ext = np.empty(2 * n, dtype=np.int64)
    info = native.band_lu(ab.copy(order="F"), kl, ku, piv, ext)
    _, _, info_l = sla.lapack.dgbtrf(ab.copy(order="F"), kl, ku)
    assert info == info_l == 21
    assert band_lu.BandFactorizer(kl, ku).factor(ab.copy(order="F")) is None


def test_bad_arrays_are_refused():
    n, kl, ku = 10, 2, 2
    ab = np.zeros((2 * kl + ku + 1, n))  # C order
    piv = np.empty(n, dtype=np.int64)
    ext = np.empty(2 * n, dtype=np.int64)
    with pytest.raises(ValueError, match="Fortran order"):
        native.band_lu(ab, kl, ku, piv, ext)
    with pytest.raises(ValueError, match="2 kl"):
        native.band_lu(np.zeros((3, n), order="F"), kl, ku, piv, ext)


def _captured_qps(task, monkeypatch) -> list[tuple]:
    """The QPs ``(H, g, A, b)`` the basis backend solves while planning ``task``."""
    from ffplanner.solvers import qp_basis

    qps: list[tuple] = []
    solve = qp_basis.BasisQP.solve

    def spy(self, H, g, A, b, *args, **kwargs):
        qps.append((H.copy(), g.copy(), A.copy(), b.copy()))
        return solve(self, H, g, A, b, *args, **kwargs)

    with monkeypatch.context() as m:
        m.setattr(qp_basis.BasisQP, "solve", spy)
        ffplanner.plan(task)
    return qps


@pytest.mark.parametrize("robot", ["serial_cart", "kinova_elastic"])
def test_the_compiled_basis_step_is_the_python_one(robot, monkeypatch):
    # the same QPs, each solved by a backend on the compiled kernels and by one on
    # LAPACK's factors and the Python path, from the same basis
    from ffplanner.solvers.basis_cache import BasisCache
    from ffplanner.solvers.qp_basis import BasisQP

    task = given_grid_task(ROOT / "robots" / robot / "task.yaml")
    qps = _captured_qps(task, monkeypatch)
    nlp = ffplanner.build(task.problem, task.transcription)
    assert len(qps) >= 3
    cache = BasisCache()
    compiled = BasisQP(nlp.var_node, nlp.row_node, cache=cache)
    python = BasisQP(nlp.var_node, nlp.row_node, cache=cache, compiled=False)
    for k, (H, g, A, b) in enumerate(qps):
        ref, sol = python.solve(H, g, A, b), compiled.solve(H, g, A, b)
        assert sol.status == ref.status == "solved"
        scale = max(1.0, np.abs(ref.d).max())
        assert np.abs(sol.d - ref.d).max() <= 1e-9 * scale, k
        assert np.abs(sol.y - ref.y).max() <= 1e-8 * max(1.0, np.abs(ref.y).max()), k
    assert python.compiled_solves == 0
    assert compiled.compiled_solves == compiled.basis_solves >= len(qps) - 1


def test_a_pattern_cache_derives_once_per_pattern():
    import scipy.sparse as sp

    from ffplanner.solvers.pattern_cache import PatternCache

    calls = []
    cache = PatternCache(lambda M: calls.append(M.nnz) or M.nnz)
    A = sp.random(30, 20, density=0.2, format="csc", random_state=1)
    same = sp.csc_matrix((2 * A.data, A.indices, A.indptr), shape=A.shape)  # shared arrays
    equal = sp.csc_matrix((A.data, A.indices.copy(), A.indptr.copy()), shape=A.shape)
    other = sp.random(30, 20, density=0.3, format="csc", random_state=2)
    assert [cache.get(M) for M in (A, same, equal)] == [A.nnz] * 3
    assert calls == [A.nnz]  # new values, the same pattern: derived once
    assert cache.get(other) == other.nnz and calls == [A.nnz, other.nnz]
