"""The acceleration regularization ``ε_a Σ h ‖qdd‖²`` gives the free start and end states
of a lightly damped elastic chain curvature: without it the QP's reduced Hessian is
flat along them (the Newton steps there are huge and the line search cuts them)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from chain_factory import Chain, write_chain

import ffplanner
from ffplanner.solvers.qp import KKTQP
from ffplanner.transcription.guess import rigid_guess


def _reduced_curvatures(task) -> np.ndarray:
    """Eigenvalues of the Gauss–Newton reduced Hessian ``Zᵀ H Z`` (``Z`` an orthonormal
    basis of the Jacobian's null space) at the rigid guess."""
    nlp = ffplanner.build(task.problem, task.transcription)
    x = rigid_guess(nlp, task.problem.seed)
    c, J = nlp.constraints_and_jacobian(x)
    H = nlp.lagrangian_hessian(x, np.zeros(nlp.n_eq))
    kkt = KKTQP(nlp.var_node, nlp.row_node)
    kkt.solve(H, nlp.objective_gradient(x), J, -c)
    n, r = nlp.n, nlp.n - nlp.n_eq
    E = np.zeros((n + nlp.n_eq, r + 4))
    E[:n] = np.random.default_rng(0).standard_normal((n, r + 4))
    U = np.linalg.svd(kkt.apply_inverse(E)[:n], full_matrices=False)[0][:, :r]
    # a basis of the null space, to the precision the KKT inverse has: without the term it
    # is nearly singular (|J U| / |J| measured 2e-8 without it, 2e-12 with it)
    assert np.abs(J @ U).max() < 1e-7 * np.abs(J).max()
    return np.linalg.eigvalsh(U.T @ (H @ U))


def test_the_fast_boundary_modes_get_curvature(tmp_path):
    task = ffplanner.load_task(write_chain(tmp_path, Chain(9, 60.0, 0.1, line=0.2, nodes=120)))
    task = task.override(tol=0)
    assert task.transcription.acceleration_regularization == pytest.approx(1e-8)  # the default
    flat = _reduced_curvatures(
        replace(task, transcription=replace(task.transcription, acceleration_regularization=0.0))
    )
    regular = _reduced_curvatures(task)
    # 2 nv free directions; measured at N = 120: smallest 5e-15 without the term, 1.7e-10 with
    assert len(flat) == len(regular) == 18
    assert flat.min() < 1e-13
    assert regular.min() > 1e3 * flat.min() and regular.min() > 1e-12


def test_bad_acceleration_weight_names_the_field(tmp_path):
    path = write_chain(tmp_path, Chain(5, 30.0, 0.1))
    text = path.read_text().replace("regularization: {", "regularization: {acceleration: -1.0, ")
    path.write_text(text)
    with pytest.raises(ffplanner.errors.ConfigError) as err:
        ffplanner.load_task(path)
    assert "regularization.acceleration" in str(err.value) and str(path) in str(err.value)
