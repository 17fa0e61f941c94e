"""The equality-QP backends agree with each other and with a dense reference solve."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
from factories import serial_task

import ffplanner
from ffplanner.planner import build
from ffplanner.solvers.qp import KKTQP
from ffplanner.solvers.qp_basis import BasisQP
from ffplanner.transcription.guess import rigid_guess


def _dense_reference(H, g, A, b):
    """The KKT system solved densely (the QPs here are small enough)."""
    n, m = A.shape[1], A.shape[0]
    K = np.block([[H.toarray(), A.T.toarray()], [A.toarray(), np.zeros((m, m))]])
    sol = np.linalg.solve(K, np.concatenate([-g, b]))
    return sol[:n], sol[n:]


def _first_qp(task):
    """The first SQP subproblem of ``task`` (from the rigid guess): nlp, H, g, A, b."""
    nlp = build(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    g = nlp.objective_gradient(x)
    c, A = nlp.constraints_and_jacobian(x)
    H = nlp.lagrangian_hessian(x, np.zeros(nlp.n_eq))
    return nlp, sp.csc_matrix(H), g, sp.csc_matrix(A), -c


@pytest.fixture(scope="module")
def serial_qp():
    """The first SQP subproblem of the serial task at N = 40."""
    return _first_qp(serial_task(nodes=40))


def _small_qp():
    """A random 12-unknown, 9-row QP on 4 nodes: var_node, row_node, H, g, A, b."""
    rng = np.random.default_rng(3)
    n, m = 12, 9
    A = sp.csc_matrix(sp.random(m, n, density=0.6, random_state=4, format="csc") + sp.eye(m, n, format="csc"))
    A.sum_duplicates()
    H = sp.csc_matrix(np.diag(rng.uniform(1.0, 2.0, n)))
    g, b = rng.standard_normal(n), rng.standard_normal(m)
    return np.repeat(np.arange(4), 3), np.repeat(np.arange(3), 3), H, g, A, b


def _with_a_basic_column_zeroed(A, free):
    """``A`` with its first basic column zeroed: the same pattern, ``A_B`` singular, ``A``
    still of full rank; and that column."""
    A2 = A.copy()
    j = int(np.setdiff1d(np.arange(A.shape[1]), free)[0])
    A2.data[A2.indptr[j] : A2.indptr[j + 1]] = 0.0
    return A2, j


def _assert_dense(sol, H, g, A, b, rel=1e-6):
    """``sol`` is the dense solution of the QP, to ``rel`` of its largest entries."""
    d_ref, y_ref = _dense_reference(H, g, A, b)
    assert sol.status == "solved"
    assert np.abs(sol.d - d_ref).max() <= rel * np.abs(d_ref).max()
    assert np.abs(sol.y - y_ref).max() <= rel * np.abs(y_ref).max()


def _other_rhs(g, b, seed):
    """Another right-hand side of the QP's size (a second-order correction's)."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal(len(g)), 1e-3 * rng.standard_normal(len(b)), rng


def _kkt_residual(H, g, A, b, d, y):
    return max(np.abs(H @ d + g + A.T @ y).max(), np.abs(A @ d - b).max())


def test_basis_qp_matches_kkt_and_dense(serial_qp):
    nlp, H, g, A, b = serial_qp
    d_ref, y_ref = _dense_reference(H, g, A, b)
    kkt = KKTQP(nlp.var_node, nlp.row_node).solve(H, g, A, b)
    qp = BasisQP(nlp.var_node, nlp.row_node)
    first = qp.solve(H, g, A, b)  # basis picked by the band LU of Aᵀ
    assert (qp.kkt_solves, qp.basis_solves) == (0, 1)
    assert len(qp.free) == nlp.n - nlp.n_eq == 8
    # the robust pick (null space through the KKT LU, pivoted QR)
    robust = BasisQP(nlp.var_node, nlp.row_node)
    robust._lu_tried = True
    second = robust.solve(H, g, A, b)  # by the KKT LU, which also picks the basis
    third = robust.solve(H, g, A, b)  # by that basis
    assert (robust.kkt_solves, robust.basis_solves) == (1, 1)
    for s in (kkt, first, second, third):
        assert s.status == "solved"
        assert _kkt_residual(H, g, A, b, s.d, s.y) < 1e-10
        # the reduced Hessian spans curvatures 1e-11 .. 1e-7: agreement to ~1e-7 relative
        assert np.abs(s.d - d_ref).max() <= 1e-6 * np.abs(d_ref).max()
        assert np.abs(s.y - y_ref).max() <= 1e-6 * np.abs(y_ref).max()


def test_a_qp_with_the_last_matrices_reuses_their_factorization(serial_qp):
    """A second-order correction solves with the step's H and A and another right-hand
    side: the basis QP reuses the LU of A_B, Z and the reduced Hessian (no new LU), and
    the solution is the dense one; a changed A factorizes anew."""
    nlp, H, g, A, b = serial_qp
    qp = BasisQP(nlp.var_node, nlp.row_node)
    qp.solve(H, g, A, b)
    factors = []
    original = qp._factor
    qp._factor = lambda values: factors.append(1) or original(values)
    g2, b2, rng = _other_rhs(g, b, 3)
    again = qp.solve(H, g2, A.copy(), b2)
    assert factors == []
    _assert_dense(again, H, g2, A, b2)
    A3 = A.copy()
    A3.data = A3.data * (1.0 + 1e-6 * rng.standard_normal(A3.nnz))
    third = qp.solve(H, g2, A3, b2)
    fresh = BasisQP(nlp.var_node, nlp.row_node).solve(H, g2, A3, b2)
    assert factors == [1] and third.status == fresh.status == "solved"
    assert np.abs(third.d - fresh.d).max() <= 1e-8 * np.abs(fresh.d).max()
    assert np.abs(third.d - again.d).max() > 1e-6 * np.abs(fresh.d).max()  # A3 is not A


@pytest.mark.parametrize("banded", [True, False])
def test_the_kkt_lu_reuses_the_factorization_of_the_last_matrices(serial_qp, banded):
    """The KKT LU path likewise (the problems whose basis does not hold: on a Panda with a
    fast unstable zero-dynamics mode, N = 1009, 5 of 18 factorizations in six
    iterations were of the matrices just factorized); another H or A factorizes anew."""
    nlp, H, g, A, b = serial_qp
    qp = KKTQP(nlp.var_node, nlp.row_node, banded=banded)
    first = qp.solve(H, g, A, b)
    g2, b2, rng = _other_rhs(g, b, 5)
    again = qp.solve(H.copy(), g2, A.copy(), b2)
    assert first.iterations == 1 and again.iterations == 0  # the factorizations made
    _assert_dense(again, H, g2, A, b2)
    H3 = H.copy()
    H3.data = H3.data * (1.0 + 1e-3 * rng.standard_normal(H3.nnz))
    third = qp.solve(H3, g2, A, b2)
    assert third.iterations == 1
    _assert_dense(third, H3, g2, A, b2)


def test_basis_qp_falls_back_when_its_basis_goes_singular():
    var_node, row_node, H, g, A, b = _small_qp()
    qp = BasisQP(var_node, row_node)
    qp.solve(H, g, A, b)
    assert qp.basis_solves == 1
    A2, j = _with_a_basic_column_zeroed(A, qp.free)
    d_ref, y_ref = _dense_reference(H, g, A2, b)
    s = qp.solve(H, g, A2, b)
    assert s.status == "solved" and qp.kkt_solves == 1 and qp.basis_solves == 1
    assert np.allclose(s.d, d_ref, atol=1e-10) and np.allclose(s.y, y_ref, atol=1e-10)
    assert j in qp.free  # the new basis frees the column that went to zero
    s = qp.solve(H, g, A2, b)
    assert qp.basis_solves == 2 and np.allclose(s.d, d_ref, atol=1e-10)


def test_a_wide_band_gets_the_basis_once(monkeypatch):
    """Over ``BASIS_BAND_WIDE`` a basis that fails its check is not picked again (each
    pick there costs a wide KKT LU: the flexible hub's QPs at N = 400 took 3.0 s with
    three failed picks, 1.7 s with one, 1.2 s with none); below it, it is (the test
    above)."""
    import ffplanner.solvers.qp_basis as qb

    monkeypatch.setattr(qb, "BASIS_BAND_WIDE", 1)  # this small QP counts as wide
    var_node, row_node, H, g, A, b = _small_qp()
    qp = BasisQP(var_node, row_node, cache=None)
    qp.solve(H, g, A, b)
    assert qp.basis_solves == 1
    A2, _ = _with_a_basic_column_zeroed(A, qp.free)
    d_ref, _ = _dense_reference(H, g, A2, b)
    for _ in range(2):
        s = qp.solve(H, g, A2, b)
        assert s.status == "solved" and np.allclose(s.d, d_ref, atol=1e-10)
    assert not qp.usable and (qp.kkt_solves, qp.basis_solves) == (2, 1)


def test_the_basis_qp_holds_on_a_wide_band(tmp_path):
    """The flexible link with 16 segments (17 DOF; half-bands of A over 48, r = 34):
    the basis QP solves it, as the KKT LU does, in half the time (docs/qp-basis.md)."""
    from ffplanner.model.flexible import write_flexible_link

    task = ffplanner.load_task(write_flexible_link(tmp_path, 16, nodes=30)).override(tol=0)
    nlp, H, g, A, b = _first_qp(task)
    qp = BasisQP(nlp.var_node, nlp.row_node, cache=None)
    s = qp.solve(H, g, A, b)
    ref = KKTQP(nlp.var_node, nlp.row_node).solve(H, g, A, b)
    assert qp._wide and qp.basis_solves == 1 and qp.kkt_solves == 0
    assert np.abs(s.d - ref.d).max() <= 1e-6 * np.abs(ref.d).max()


def test_many_free_directions_stay_with_the_kkt_lu(serial_qp):
    nlp, H, g, A, b = serial_qp
    qp = BasisQP(nlp.var_node, nlp.row_node, max_free=4)
    for _ in range(2):
        s = qp.solve(H, g, A, b)
    assert qp.basis_solves == 0 and qp.kkt_solves == 2 and s.status == "solved"
    assert _kkt_residual(H, g, A, b, s.d, s.y) < 1e-10


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
@pytest.mark.parametrize("formulation", ["minimal", "absolute"])
def test_sqp_backends_agree(formulation):
    task = serial_task(nodes=40, formulation=formulation)
    results = {}
    for backend in ("basis", "kkt"):
        t = replace(task, solver=replace(task.solver, qp_backend=backend))
        results[backend] = ffplanner.plan(t)
    a, k = results["basis"], results["kkt"]
    assert a.converged and k.converged
    assert a.iterations == k.iterations
    assert abs(a.objective - k.objective) <= 1e-9 * abs(k.objective)
    assert np.abs(a.u - k.u).max() <= 1e-6 * np.abs(k.u).max()


def test_basis_pick_is_cached_across_solves_and_replaced_when_it_fails(serial_qp):
    from ffplanner.solvers.basis_cache import BasisCache

    nlp, H, g, A, b = serial_qp
    cache = BasisCache()
    first = BasisQP(nlp.var_node, nlp.row_node, cache=cache)
    s1 = first.solve(H, g, A, b)
    assert not first.cached_pick and cache.hits == 0
    again = BasisQP(nlp.var_node, nlp.row_node, cache=cache)
    s2 = again.solve(H, g, A, b)
    assert again.cached_pick and cache.hits == 1 and (again.kkt_solves, again.basis_solves) == (0, 1)
    assert np.array_equal(again.free, first.free)
    assert np.abs(s2.d - s1.d).max() <= 1e-12 * np.abs(s1.d).max()
    # no cache: every object picks its own
    own = BasisQP(nlp.var_node, nlp.row_node, cache=None)
    own.solve(H, g, A, b)
    assert not own.cached_pick and cache.hits == 1


def test_a_cached_pick_that_fails_is_replaced():
    from ffplanner.solvers.basis_cache import BasisCache

    rng = np.random.default_rng(3)
    n, m = 12, 9
    var_node, row_node = np.repeat(np.arange(4), 3), np.repeat(np.arange(3), 3)
    A = sp.csc_matrix(sp.random(m, n, density=0.6, random_state=4, format="csc") + sp.eye(m, n, format="csc"))
    A.sum_duplicates()
    H = sp.csc_matrix(np.diag(rng.uniform(1.0, 2.0, n)))
    g, b = rng.standard_normal(n), rng.standard_normal(m)
    cache = BasisCache()
    first = BasisQP(var_node, row_node, cache=cache)
    first.solve(H, g, A, b)
    # the same pattern with other values: a basic column of the cached pick is zero
    A2 = A.copy()
    j = np.setdiff1d(np.arange(n), first.free)[0]
    A2.data[A2.indptr[j] : A2.indptr[j + 1]] = 0.0
    d_ref, _ = _dense_reference(H, g, A2, b)
    second = BasisQP(var_node, row_node, cache=cache)
    s = second.solve(H, g, A2, b)
    assert second.cached_pick and second.kkt_solves == 1 and np.allclose(s.d, d_ref, atol=1e-10)
    third = BasisQP(var_node, row_node, cache=cache)  # finds the replacement
    s = third.solve(H, g, A2, b)
    assert third.cached_pick and j in third.free and third.kkt_solves == 0
    assert np.allclose(s.d, d_ref, atol=1e-10)


def test_every_registered_backend_solves_the_same_qp(serial_qp):
    """The registry builds each backend by name; all of them find the dense solution."""
    from ffplanner.solvers.backends import REGISTRY, QPStructure, make_backend, resolve
    from ffplanner.solvers.qp import BACKENDS

    assert set(BACKENDS) == set(REGISTRY) | {"auto"}
    assert resolve("auto", 0) == "basis" and resolve("auto", 3) == "nullspace"
    nlp, H, g, A, b = serial_qp
    d_ref, _ = _dense_reference(H, g, A, b)
    ref_value = 0.5 * d_ref @ (H @ d_ref) + g @ d_ref
    for name in REGISTRY:
        sol = make_backend(name, QPStructure(nlp.var_node, nlp.row_node)).solve(H, g, A, b)
        assert sol.status == "solved", name
        assert np.abs(A @ sol.d - b).max() < 1e-7, name
        # the reduced Hessian is nearly flat (curvatures 1e-11 .. 1e-7): the QP's value
        # is what every backend must reach; ProxSuite's iterate stays far in d
        value = 0.5 * sol.d @ (H @ sol.d) + g @ sol.d
        assert abs(value - ref_value) < 1e-6 * max(1.0, abs(ref_value)), name
        if name != "proxsuite":
            assert np.abs(sol.d - d_ref).max() < 1e-5 * max(1.0, np.abs(d_ref).max()), name


def test_wide_bands_factorize_by_lapack_on_one_blas_thread(tmp_path):
    """Many DOF per node (the flexible link, 8 segments): the basis and the KKT band LU
    run LAPACK's blocked code, under a one-thread BLAS limit, and agree with SuperLU."""
    from ffplanner.model.flexible import write_flexible_link
    from ffplanner.solvers.band_lu import band_threads

    task = ffplanner.load_task(write_flexible_link(tmp_path, 8, nodes=20)).override(tol=0)
    nlp = build(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    g = nlp.objective_gradient(x)
    c, A = nlp.constraints_and_jacobian(x)
    H = nlp.lagrangian_hessian(x, np.zeros(nlp.n_eq))
    ref = KKTQP(nlp.var_node, nlp.row_node, banded=False).solve(H, g, A, -c)
    kkt = KKTQP(nlp.var_node, nlp.row_node)
    s_kkt = kkt.solve(H, g, A, -c)
    assert kkt.use_band and max(kkt.kl, kkt.ku) >= 32
    qp = BasisQP(nlp.var_node, nlp.row_node, cache=None)
    s_basis = qp.solve(H, g, A, -c)
    assert qp.basis_solves == 1 and max(qp.basis.kl, qp.basis.ku) >= 32
    for s in (ref, s_kkt, s_basis):
        assert s.status == "solved" and _kkt_residual(H, g, A, -c, s.d, s.y) < 1e-9 * max(
            1.0, np.abs(c).max()
        )
    assert np.abs(s_basis.d - ref.d).max() <= 1e-6 * np.abs(ref.d).max()
    with band_threads(40, 40):  # the limit holds inside and is lifted after
        from threadpoolctl import threadpool_info

        assert all(i["num_threads"] == 1 for i in threadpool_info() if i["user_api"] == "blas")


def test_a_pattern_on_which_no_basis_holds_goes_to_the_kkt_lu_at_once(serial_qp):
    """After three failed picks the pattern is refused: a later backend object for the
    same Jacobian pattern (the SQP's other Hessian model, a re-solve) neither picks nor
    tries a basis, and still solves the QP exactly."""
    from ffplanner.solvers.basis_cache import BasisCache

    nlp, H, g, A, b = serial_qp
    cache = BasisCache()
    failing = BasisQP(nlp.var_node, nlp.row_node, cache=cache, residual_tol=-1.0)  # no basis passes
    for _ in range(4):
        failing.solve(H, g, A, b)
    assert failing.basis_solves == 0 and not failing.usable
    key = cache.key(nlp.var_node, nlp.row_node, A)
    assert cache.refused(key) and cache.get(key) is None
    later = BasisQP(nlp.var_node, nlp.row_node, cache=cache)
    sol = later.solve(H, g, A, b)
    assert later.kkt_solves == 1 and later.basis_solves == 0 and later.free is None
    assert _kkt_residual(H, g, A, b, sol.d, sol.y) < 1e-9 * max(1.0, np.abs(b).max())
    fresh = BasisQP(nlp.var_node, nlp.row_node, cache=BasisCache())  # another cache: basis again
    fresh.solve(H, g, A, b)
    assert fresh.basis_solves == 1
    # the refusal belongs to the model that made it: another model with the same pattern
    # (another chain of as many links) still picks a basis
    other = BasisQP(nlp.var_node, nlp.row_node, cache=cache, scope=b"another model")
    other.solve(H, g, A, b)
    assert other.basis_solves == 1 and cache.refused(key) and not cache.refused(key, b"another model")


def test_model_digest_follows_the_values():
    """The refusals' scope: the same model gives the same digest, a changed spring or
    damper another one."""
    from factories import serial_task

    from ffplanner.model.digest import model_digest
    from ffplanner.problem.parameters import apply_parameters

    task = serial_task()
    d0 = model_digest(task.problem.system)
    assert model_digest(serial_task().problem.system) == d0
    for change in ({"stiffness.joint3": 55.0}, {"damping.joint3": 0.2}):
        assert model_digest(apply_parameters(task, change).problem.system) != d0
