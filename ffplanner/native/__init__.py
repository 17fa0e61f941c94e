"""Compiled code where it pays: the node loop of :meth:`ffplanner.model.system.System.
evaluate_nodes` (``nodes.cpp``, Pinocchio's RNEA derivatives at every node in one call) and
the forward dynamics of the accuracy estimate's RK4 stages (:func:`aba`).

The extension ``nodes_ext`` is built when the package is installed (``setup.py``, against
the headers of the ``pin`` wheel that pip installs for the build) and used only when the
Pinocchio it runs with is the version it was compiled against; otherwise
:data:`UNAVAILABLE` says why and the Python loop runs (the results are the same to the
last bit: ``tests/test_native.py``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin  # loads the libraries the extension links (before it is imported)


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


def available() -> bool:
    """Whether the compiled node loop is used."""
    return EXTENSION is not None


def rnea_derivatives(
    model: pin.Model,
    data: pin.Data,
    Q: np.ndarray,
    V: np.ndarray,
    A: np.ndarray,
    DQ: np.ndarray,
    DV: np.ndarray,
    M: np.ndarray,
    TAU: np.ndarray,
    J: np.ndarray,
    joints: np.ndarray,
    T: np.ndarray,
) -> None:
    """At every node ``k``: ``computeRNEADerivatives(q_k, v_k, a_k)`` into ``DQ[k]``,
    ``DV[k]``, ``M[k]`` (symmetric), ``TAU[k]`` [N, N m], the world-frame joint Jacobians
    ``data.J`` into ``J[k]`` and the placements ``oMi`` of ``joints`` into ``T[k, i]``
    (4 × 4, m). Arrays C-contiguous float64 of shapes (N, nq), (N, nv) ×2, (N, nv, nv)
    ×3, (N, nv), (N, 6, nv), int64 (len,), (N, len, 4, 4); written in place."""
    if EXTENSION is None:
        raise RuntimeError(f"the compiled node loop is not available: {UNAVAILABLE}")
    N, nv = V.shape
    shapes = {
        "DQ": (DQ, (N, nv, nv)),
        "DV": (DV, (N, nv, nv)),
        "M": (M, (N, nv, nv)),
        "TAU": (TAU, (N, nv)),
        "J": (J, (N, 6, nv)),
        "T": (T, (N, len(joints), 4, 4)),
    }
    for name, (arr, shape) in shapes.items():
        if arr.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    EXTENSION.rnea_derivatives(
        model,
        data,
        Q,
        V,
        A,
        DQ.reshape(N * nv, nv),
        DV.reshape(N * nv, nv),
        M.reshape(N * nv, nv),
        TAU,
        J.reshape(6 * N, nv),
        joints,
        T.reshape(-1, 4),
    )


def aba(model: pin.Model, data: pin.Data, Q: np.ndarray, V: np.ndarray, TAU: np.ndarray) -> np.ndarray:
    """``pin.aba(q_k, v_k, τ_k)`` for every row ``k`` of ``Q`` (N, nq), ``V`` and ``TAU``
    (N, nv) [N, N m]; the accelerations (N, nv) [m/s², rad/s²]."""
    if EXTENSION is None:
        raise RuntimeError(f"the compiled node loop is not available: {UNAVAILABLE}")
    Q, V, TAU = (np.ascontiguousarray(a, dtype=float) for a in (Q, V, TAU))
    acc = np.empty_like(V)
    EXTENSION.aba(model, data, Q, V, TAU, acc)
    return acc
