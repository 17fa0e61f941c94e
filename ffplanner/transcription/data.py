"""The evaluation buffers of an NLP (the model/data split of Pinocchio and Crocoddyl):
the :class:`~ffplanner.transcription.nlp.NLP` holds what does not change between
evaluations (layout, patterns, constants), an :class:`NLPData` what each evaluation
writes. ``NLP.create_data()`` makes one; the NLP keeps a default one for its own calls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class NLPData:
    """Per-node values of one evaluation, preallocated (leading axis: the node).

    Attributes:
        R: dynamics residuals (N, nv); Y: outputs (N, ny); Jy: output Jacobians
            (N, ny, nv); dq, dv, M: the residual's derivatives in q, v, qdd (N, nv, nv);
        PHI: closure residuals (N, m); BT: closure Jacobians transposed (N, nv, m);
        dJv: ``∂(J_y v)/∂q`` (N, ny, nv) and Hggl: ``Σ ν_i ∇²y_i`` (N, nv, nv) of the
            stabilized servo constraints;
        jac: the constraint Jacobian's values in its pattern's block order (the
            constant entries set once).
    """

    R: np.ndarray
    Y: np.ndarray
    Jy: np.ndarray
    dq: np.ndarray
    dv: np.ndarray
    M: np.ndarray
    PHI: np.ndarray
    BT: np.ndarray
    dJv: np.ndarray
    Hggl: np.ndarray
    jac: np.ndarray

    @classmethod
    def allocate(cls, N: int, nv: int, ny: int, m: int, stabilized: bool, jac: np.ndarray) -> NLPData:
        """Buffers for ``N`` nodes; ``jac`` (the pattern's values with the constants) is copied."""
        e = np.empty
        ns = N if stabilized else 0
        return cls(
            R=e((N, nv)),
            Y=e((N, ny)),
            Jy=e((N, ny, nv)),
            dq=e((N, nv, nv)),
            dv=e((N, nv, nv)),
            M=e((N, nv, nv)),
            PHI=e((N, m)),
            BT=e((N, nv, m)),
            dJv=e((ns, ny, nv)),
            Hggl=e((ns, nv, nv)),
            jac=jac.copy(),
        )
