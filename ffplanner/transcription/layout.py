"""Where things are in the transcribed NLP: the unknowns of each node and the rows of
each constraint block.

:class:`NodeLayout` is the node's unknowns ``(q, v, qdd, a, λ, u, ν)`` in two
coordinate sets: the *stored* iterate ``x`` (``q`` with the model's ``nq`` configuration
coordinates) and the *tangent* step ``d`` (``q`` with ``nv``); it splits, joins and
retracts iterates and says which node each unknown belongs to. :class:`RowLayout` is the
equality rows, block by block, and the node of every row. The limits, the initial guess
and the QP backends read the NLP through these two objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

#: the per-node blocks, in their order within a node
BLOCKS = ("q", "v", "qdd", "a", "lam", "u", "ggl")


@dataclass(frozen=True)
class NodeLayout:
    """The unknowns of an ``N``-node transcription.

    Attributes:
        N: nodes; nq, nv: configuration and velocity coordinates; m: closure
            multipliers λ; nu: controls; nggl: GGL multipliers ν per node (block ``ggl``) (0 unless the
            servo constraints are stabilized).
        euclidean: ``q`` is a vector space (steps add); else steps are integrated with
            Pinocchio's ``integrate`` on ``model``.
    """

    N: int
    nq: int
    nv: int
    m: int
    nu: int
    nggl: int = 0
    euclidean: bool = True
    model: pin.Model | None = field(default=None, compare=False, repr=False)

    @property
    def sizes(self) -> dict[str, int]:
        """Tangent size of each block in a node."""
        nv = self.nv
        return {"q": nv, "v": nv, "qdd": nv, "a": nv, "lam": self.m, "u": self.nu, "ggl": self.nggl}

    @property
    def store_sizes(self) -> dict[str, int]:
        """Stored size of each block in a node (``q`` has ``nq`` entries)."""
        return {**self.sizes, "q": self.nq}

    @property
    def off(self) -> dict[str, int]:
        """Tangent offset of each block within a node."""
        return _offsets(self.sizes)

    @property
    def soff(self) -> dict[str, int]:
        """Stored offset of each block within a node."""
        return _offsets(self.store_sizes)

    @property
    def nx(self) -> int:
        """Tangent unknowns per node."""
        return 4 * self.nv + self.m + self.nu + self.nggl

    @property
    def nxs(self) -> int:
        """Stored unknowns per node."""
        return self.nq + 3 * self.nv + self.m + self.nu + self.nggl

    @property
    def n(self) -> int:
        """Tangent unknowns (the length of a step)."""
        return self.N * self.nx

    @property
    def n_store(self) -> int:
        """Stored unknowns (the length of an iterate)."""
        return self.N * self.nxs

    @property
    def var_node(self) -> np.ndarray:
        """Node of every tangent unknown, shape (n,)."""
        return np.repeat(np.arange(self.N), self.nx)

    def cols(self, block: str, size: int | None = None) -> np.ndarray:
        """Tangent column indices of ``block`` (its first ``size`` entries) in every
        node, shape (N, size)."""
        size = self.sizes[block] if size is None else size
        return np.arange(self.N)[:, None] * self.nx + self.off[block] + np.arange(size)[None, :]

    def store_cols(self, block: str, size: int | None = None) -> np.ndarray:
        """Stored indices of ``block`` in every node, shape (N, size)."""
        size = self.store_sizes[block] if size is None else size
        return np.arange(self.N)[:, None] * self.nxs + self.soff[block] + np.arange(size)[None, :]

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Views ``q (N, nq), v, qdd, a (N, nv), lam (N, m), u (N, nu), ggl (N, nggl)``
        into the stored iterate ``x``."""
        X = x.reshape(self.N, self.nxs)
        out = {}
        for b, (o, s) in zip(BLOCKS, _spans(self.store_sizes), strict=True):
            out[b] = X[:, o : o + s]
        return out

    def join(self, q, v, qdd, a, lam, u, ggl=None) -> np.ndarray:
        """Flat stored iterate from the per-node arrays (``ggl`` zero when not given)."""
        if ggl is None:
            ggl = np.zeros((self.N, self.nggl))
        return np.hstack([q, v, qdd, a, lam, u, ggl]).ravel().copy()

    def retract(self, x: np.ndarray, d: np.ndarray, alpha: float = 1.0) -> np.ndarray:
        """``x ⊕ α d``: additive except for ``q``, which is integrated on the
        configuration manifold."""
        if self.euclidean:
            return x + alpha * d
        assert self.model is not None  # a non-Euclidean layout is built with its model
        X = x.reshape(self.N, self.nxs).copy()
        Dm = d.reshape(self.N, self.nx)
        nq, nv = self.nq, self.nv
        for k in range(self.N):
            X[k, :nq] = pin.integrate(self.model, X[k, :nq], alpha * Dm[k, :nv])
        X[:, nq:] += alpha * Dm[:, nv:]
        return X.ravel()


def _spans(sizes: dict[str, int]) -> list[tuple[int, int]]:
    out, o = [], 0
    for b in BLOCKS:
        out.append((o, sizes[b]))
        o += sizes[b]
    return out


def _offsets(sizes: dict[str, int]) -> dict[str, int]:
    return {b: o for b, (o, _) in zip(BLOCKS, _spans(sizes), strict=True)}


#: where a row block sits in time: one set of rows per node, per interval, or at one end
PLACES = ("node", "interval", "first", "last")


@dataclass
class RowLayout:
    """The equality rows, block by block in their order in ``c(x)``.

    Attributes:
        N: nodes.
        slices: the rows of each block.
        n_eq: rows in all.
    """

    N: int
    slices: dict[str, slice] = field(default_factory=dict)
    n_eq: int = 0
    _places: dict[str, tuple[str, int]] = field(default_factory=dict, repr=False)

    def add(self, name: str, place: str, size: int) -> slice:
        """Append block ``name``: ``size`` rows per node (``place = "node"``), per
        interval (``"interval"``) or once at the first or last node."""
        if place not in PLACES:
            raise ValueError(f"row place {place!r} is not one of {PLACES}")
        count = {"node": self.N, "interval": self.N - 1}.get(place, 1) * size
        sl = slice(self.n_eq, self.n_eq + count)
        self.slices[name] = sl
        self._places[name] = (place, size)
        self.n_eq += count
        return sl

    def __contains__(self, name: str) -> bool:
        return name in self.slices

    def rows(self, name: str) -> np.ndarray:
        """Row indices of a per-node or per-interval block, shape (nodes, size); of a
        one-end block, shape (size,)."""
        place, size = self._places[name]
        sl = self.slices[name]
        r = np.arange(sl.start, sl.stop)
        return r if place in ("first", "last") else r.reshape(-1, size)

    @property
    def node(self) -> np.ndarray:
        """Node of every row, shape (n_eq,) (the rows of interval k belong to node k)."""
        out = np.empty(self.n_eq, dtype=np.int64)
        for name, sl in self.slices.items():
            place, size = self._places[name]
            if place == "node":
                out[sl] = np.repeat(np.arange(self.N), size)
            elif place == "interval":
                out[sl] = np.repeat(np.arange(self.N - 1), size)
            else:
                out[sl] = 0 if place == "first" else self.N - 1
        return out
