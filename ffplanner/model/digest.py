"""A digest of a model's values, for caches whose entries hold for one model only (the
basis cache's refusals, :mod:`ffplanner.solvers.basis_cache`)."""

from __future__ import annotations

import hashlib

import numpy as np


def model_digest(system) -> bytes:
    """A digest of a model's values [of any unit]: its Pinocchio model's inertias, joint
    placements and gravity, and its spring, damper and input arrays ``K``, ``D``, ``A``
    (the scope of a refusal)."""
    h = hashlib.sha256()
    model = system.model
    for inertia in model.inertias:
        h.update(np.asarray(inertia.toDynamicParameters(), dtype=float).tobytes())
    for placement in model.jointPlacements:
        h.update(np.asarray(placement.homogeneous, dtype=float).tobytes())
    h.update(np.asarray(model.gravity.linear, dtype=float).tobytes())
    for arr in (system.K, system.D, system.A):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.digest()
