"""Compiled code where it pays: the node loop of :meth:`ffplanner.model.system.System.
evaluate_nodes` (``nodes.cpp``: Pinocchio's RNEA derivatives and the outputs with their
Jacobians at every node in one call), the forward dynamics of the accuracy estimate's
RK4 stages (:func:`aba`) and their derivatives for its linearization
(:func:`aba_derivatives`).

The extension ``nodes_ext`` is built when the package is installed (``setup.py``, against
the headers of the ``pin`` wheel that pip installs for the build) and used only when the
Pinocchio it runs with is the version it was compiled against; otherwise
:data:`UNAVAILABLE` says why (logged at INFO level) and the Python loop runs (the results
agree to rounding: ``tests/test_native.py``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin  # loads the libraries the extension links (before it is imported)


@dataclass(frozen=True)
class OutputSpec:
    """Outputs for :func:`evaluate_nodes`: ``outputs`` (frame id, kind, relative frame id)
    triples (kind 0 position, 1 orientation; relative -1 for the world), int64 (3 n,);
    ``refs`` the reference rotations of the orientations (identity for positions),
    (3 n, 3); ``rows`` (output, component) pairs, one per row of ``y``, int64 (2 ny,)."""

    outputs: np.ndarray
    refs: np.ndarray
    rows: np.ndarray


def _load():
    try:
        from ffplanner.native import nodes_ext
    except ImportError as exc:
        return None, f"the extension was not built ({exc})"
    if nodes_ext.PINOCCHIO_VERSION != pin.__version__:
        return None, f"built against pinocchio {nodes_ext.PINOCCHIO_VERSION}, running {pin.__version__}"
    return nodes_ext, None


#: the compiled module, or ``None``; and why it is not used (``None`` when it is)
EXTENSION, UNAVAILABLE = _load()
if UNAVAILABLE is not None:
    logging.getLogger(__name__).info("the node loop runs in Python: %s", UNAVAILABLE)


def available() -> bool:
    """Whether the compiled node loop is used."""
    return EXTENSION is not None


def _extension(what: str):
    """The compiled module, or a ``RuntimeError`` naming ``what`` and why it is missing."""
    if EXTENSION is None:
        raise RuntimeError(f"{what} is not available: {UNAVAILABLE}")
    return EXTENSION


def evaluate_nodes(
    model: pin.Model,
    data: pin.Data,
    Q: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    DQ: np.ndarray,
    DV: np.ndarray,
    M: np.ndarray,
    TAU: np.ndarray,
    Y: np.ndarray,
    JY: np.ndarray,
    spec: OutputSpec,
) -> None:
    """At every node ``k``: ``computeRNEADerivatives(q_k, v_k, a_k)`` into ``DQ[k]``,
    ``DV[k]``, ``M[k]`` (symmetric) and ``TAU[k]`` [N, N m], and the outputs of ``spec``
    with their Jacobians into ``Y[k]`` [m, rad] and ``JY[k]``, as
    :meth:`ffplanner.model.output_kinematics.OutputKinematics.fill` computes them. Arrays
    float64 of shapes (N, nq), (N, nv) ×2, (N, nv, nv) ×3, (N, nv), (N, ny), (N, ny, nv),
    the outputs C-contiguous (written in place)."""
    mod = _extension("the compiled node loop")
    N, nv = V.shape
    ny = len(spec.rows) // 2
    shapes = {
        "DQ": (DQ, (N, nv, nv)),
        "DV": (DV, (N, nv, nv)),
        "M": (M, (N, nv, nv)),
        "TAU": (TAU, (N, nv)),
        "Y": (Y, (N, ny)),
        "JY": (JY, (N, ny, nv)),
    }
    for name, (arr, shape) in shapes.items():
        if arr.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    mod.evaluate_nodes(
        model,
        data,
        Q,
        V,
        A,
        DQ.reshape(N * nv, nv),
        DV.reshape(N * nv, nv),
        M.reshape(N * nv, nv),
        TAU,
        Y,
        JY.reshape(N * ny, nv),
        spec.outputs,
        spec.refs,
        spec.rows,
    )


def aba(model: pin.Model, data: pin.Data, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray) -> np.ndarray:
    """``pin.aba(q_k, v_k, τ_k)`` for every row ``k`` of ``Q`` (N, nq), ``V`` and ``TAU``
    (N, nv) [N, N m]; the accelerations (N, nv) [m/s², rad/s²]."""
    mod = _extension("the compiled node loop")
    Q, V, TAU = (np.ascontiguousarray(a, dtype=float) for a in (Q, V, TAU))
    acc = np.empty_like(V)
    mod.aba(model, data, Q, V, TAU, acc)
    return acc


def aba_derivatives(
    model: pin.Model, data: pin.Data, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``pin.computeABADerivatives(q_k, v_k, τ_k)`` for every row ``k`` of ``Q`` (N, nq),
    ``V`` and ``TAU`` (N, nv) [N, N m]: ``∂q̈/∂q`` (tangent coordinates), ``∂q̈/∂v`` and
    ``M⁻¹`` (symmetric), each (N, nv, nv)."""
    mod = _extension("the compiled node loop")
    Q, V, TAU = (np.ascontiguousarray(a, dtype=float) for a in (Q, V, TAU))
    N, nv = V.shape
    dq, dv, minv = (np.empty((N, nv, nv)) for _ in range(3))
    mod.aba_derivatives(model, data, Q, V, TAU, *(a.reshape(N * nv, nv) for a in (dq, dv, minv)))
    return dq, dv, minv


def expm_batch(X: np.ndarray) -> np.ndarray:
    """``exp(X_k)`` for every matrix of ``X`` (K, n, n), by the degree-13 Padé
    approximant with scaling and squaring (:mod:`ffplanner.analysis.expm`); all-NaN for a
    matrix with non-finite entries."""
    mod = _extension("the compiled estimate kernels")
    K, n, _ = X.shape
    out = np.array(X, dtype=float, order="C", copy=True)
    mod.expm_batch(out.reshape(K * n, n))
    return out


def transition_products(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The running products ``P_k = Φ_k ⋯ Φ_0`` of ``phi`` (K, n, n), each scaled to
    Frobenius norm 1, with the logs of the scales summed, (K,); and ``-1``, or the first
    ``k`` whose product is not finite (the arrays are filled up to it)."""
    mod = _extension("the compiled estimate kernels")
    K, n, _ = phi.shape
    P = np.empty((K, n, n))
    log_scale = np.empty(K)
    bad = mod.transition_products(
        np.ascontiguousarray(phi, dtype=float).reshape(K * n, n), P.reshape(K * n, n), log_scale
    )
    return P, log_scale, int(bad)


def adjoint_contributions(
    phi: np.ndarray, delta: np.ndarray, jy: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """The estimate's adjoint sweep (``ffplanner.analysis.accuracy``): the output error
    each interval's defect alone adds at the ``targets`` (node indices in 1 … K), shape
    (K, T, ny), from ``phi`` (K, nx, nx), ``delta`` (K, nx) and ``jy`` (K + 1, ny, nx/2)."""
    mod = _extension("the compiled estimate kernels")
    K, nx, _ = phi.shape
    ny = jy.shape[1]
    out = np.empty((K, len(targets) * ny))
    mod.adjoint_contributions(
        np.ascontiguousarray(phi, dtype=float).reshape(K * nx, nx),
        np.ascontiguousarray(delta, dtype=float),
        np.ascontiguousarray(jy, dtype=float).reshape((K + 1) * ny, jy.shape[2]),
        int(ny),
        np.ascontiguousarray(targets, dtype=np.int64),
        out,
    )
    return out.reshape(K, len(targets), ny)


def band_lu(ab: np.ndarray, kl: int, ku: int, piv: np.ndarray, ext: np.ndarray) -> int:
    """LAPACK's unblocked band LU with partial pivoting (``dgbtf2``) in place on ``ab``
    (LAPACK's band storage, ``2 kl + ku + 1`` rows, float64, Fortran order), skipping the
    zeros inside the band; ``piv`` (int64, n) gets the 0-based pivot rows, ``ext``
    (int64, 2 n) the columns' extents for :func:`band_solve`. Returns LAPACK's ``info``
    (0, or ``j + 1`` when column ``j`` has no nonzero pivot)."""
    mod = _extension("the compiled kernels")
    if not (ab.dtype == np.float64 and ab.flags.f_contiguous and piv.dtype == ext.dtype == np.int64):
        raise ValueError("band_lu: ab must be float64 in Fortran order, piv and ext int64")
    return int(mod.band_lu(ab, int(kl), int(ku), piv, ext))


def band_solve(
    lub: np.ndarray, kl: int, ku: int, piv: np.ndarray, ext: np.ndarray, b: np.ndarray, trans: bool = False
) -> None:
    """``b ← A⁻¹ b`` (``A⁻ᵀ b`` with ``trans``) in place, with the factors, pivots and
    extents of :func:`band_lu`; ``b`` float64 (n, k) in Fortran order."""
    mod = _extension("the compiled kernels")
    if not (b.dtype == np.float64 and b.ndim == 2 and b.flags.f_contiguous):
        raise ValueError("band_solve: b must be float64 (n, k) in Fortran order")
    mod.band_solve(lub, int(kl), int(ku), piv, ext, b, bool(trans))


def ga_residual(
    X: np.ndarray,
    nv: int,
    offsets: tuple[int, int, int, int],
    coef: np.ndarray,
    alpha_m: float,
    alpha_f: float,
    out: np.ndarray,
) -> None:
    """The generalized-α residuals of every interval into ``out`` ((N − 1) 3 nv, a
    contiguous view), from the stored iterate ``X`` (N, nxs, C order) with Euclidean
    coordinates whose ``q``, ``v``, ``qdd``, ``a`` blocks (nv each) start at ``offsets``;
    ``coef`` (N − 1, 5): ``(1 − γ) h, γ h, h, (½ − β) h², β h²`` per interval [s, s²].
    The same roundings as :meth:`ffplanner.transcription.rows_scheme.SchemeRows.ga_residual`."""
    mod = _extension("the compiled kernels")
    if not (out.ndim == 1 and out.flags.c_contiguous and X.flags.c_contiguous):
        raise ValueError("ga_residual: X and out must be C-contiguous, out one-dimensional")
    mod.ga_residual(X, int(nv), *(int(o) for o in offsets), coef, float(alpha_m), float(alpha_f), out)


def basis_reduce(*args) -> None:
    """The basis QP's reduction in one call (``basis.cpp``; arguments as there, all arrays
    float64 or int64): ``Z = [−A_B⁻¹ A_F; I]``, ``Hr = Zᵀ H Z`` and ``A_B⁻¹ b`` into the
    last three arrays. Called through :mod:`ffplanner.solvers.basis_kernels`."""
    mod = _extension("the compiled kernels")
    mod.basis_reduce(*args)


def basis_apply(*args) -> int:
    """The basis QP's step and multipliers in one call (``basis.cpp``): 0, or 1 when the
    reduced system stays singular. Called through :mod:`ffplanner.solvers.basis_kernels`."""
    mod = _extension("the compiled kernels")
    return int(mod.basis_apply(*args))
