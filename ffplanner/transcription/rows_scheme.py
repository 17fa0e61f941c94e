"""The generalized-α rows, Eq. (13), on every interval (velocity, position and
pseudo-acceleration updates, with the step ``h_k`` and ``γ_k`` of each interval), the
consistent start ``a_1 − qdd_1 = 0`` and the rest rows (vanishing velocities at the
first or last node)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffplanner import native
from ffplanner.transcription.data import NLPData
from ffplanner.transcription.layout import NodeLayout, RowLayout
from ffplanner.transcription.pattern import Pattern
from ffplanner.transcription.scheme import GeneralizedAlpha


class SchemeRows:
    """Rows ``start`` (nv), ``ga`` ((N − 1) × 3 nv), ``rest_start`` and ``rest_end``."""

    def __init__(
        self,
        system,
        layout: NodeLayout,
        rows: RowLayout,
        scheme: GeneralizedAlpha,
        hk: np.ndarray,
        gamma_k: np.ndarray,
        rest_v: tuple[np.ndarray, np.ndarray],
        stabilized: bool,
    ) -> None:
        self.system = system
        self.layout = layout
        self.rows = rows
        self.scheme = scheme
        self.rest_v = rest_v
        self.stabilized = stabilized
        # the q-entries of the position rows are constant for Euclidean models without
        # the GGL correction; otherwise they are evaluated (dDifference, ∂(J_yᵀ ν)/∂q)
        self.const_q = layout.euclidean and not stabilized
        # Eq. (13)'s coefficients per interval, (N − 1, 5): (1 − γ) h, γ h, h, (½ − β) h²,
        # β h² [s, s²], formed once for the residuals (numpy and compiled, so both round
        # alike) and the Jacobian's constant entries
        h, g, b = hk[:, None], gamma_k[:, None], scheme.beta
        coef = [(1 - g) * h, g * h, h, (0.5 - b) * h**2, b * h**2]
        self.coefficients = np.ascontiguousarray(np.hstack(coef))
        # Euclidean coordinates: the residuals in one compiled call
        self.compiled = layout.euclidean and native.available()
        so = layout.soff
        self.offsets = (so["q"], so["v"], so["qdd"], so["a"])

    def _columns(self) -> tuple[np.ndarray, ...]:
        """The five coefficient columns, each (N − 1, 1)."""
        k = self.coefficients
        return tuple(k[:, i : i + 1] for i in range(5))

    def pattern(self, P: Pattern, const: dict[str, np.ndarray]) -> None:
        """Add the blocks' Jacobian entries to ``P`` and their constant values to ``const``."""
        L, s = self.layout, self.scheme
        nv, N = L.nv, L.N
        va0, va1, qv0, qa0, qa1 = self._columns()  # (N-1, 1): the entries of interval k
        if "start" in self.rows:
            r0 = self.rows.rows("start")
            P.add("start_a", r0, L.off["a"] + np.arange(nv))
            P.add("start_qdd", r0, L.off["qdd"] + np.arange(nv))
            const["start_a"] = np.ones(nv)
            const["start_qdd"] = -np.ones(nv)
        rg = self.rows.rows("ga").reshape(N - 1, 3, nv)
        rv, rq, ra = rg[:, 0], rg[:, 1], rg[:, 2]
        c0 = lambda b: L.cols(b, nv)[:-1]  # noqa: E731
        c1 = lambda b: L.cols(b, nv)[1:]  # noqa: E731
        entries: list[tuple[str, np.ndarray, np.ndarray, float | np.ndarray]] = [
            ("ga_v_v1", rv, c1("v"), 1.0),
            ("ga_v_v0", rv, c0("v"), -1.0),
            ("ga_v_a0", rv, c0("a"), -va0),
            ("ga_v_a1", rv, c1("a"), -va1),
            ("ga_q_v0", rq, c0("v"), -qv0),
            ("ga_q_a0", rq, c0("a"), -qa0),
            ("ga_q_a1", rq, c1("a"), -qa1),
            ("ga_a_a1", ra, c1("a"), 1 - s.alpha_m),
            ("ga_a_a0", ra, c0("a"), s.alpha_m),
            ("ga_a_qdd1", ra, c1("qdd"), -(1 - s.alpha_f)),
            ("ga_a_qdd0", ra, c0("qdd"), -s.alpha_f),
        ]
        if self.const_q:
            entries += [("ga_q1", rq, c1("q"), 1.0), ("ga_q0", rq, c0("q"), -1.0)]
        else:
            P.add("ga_q0", rq[:, :, None], c0("q")[:, None, :])
            P.add("ga_q1", rq[:, :, None], c1("q")[:, None, :])
        if self.stabilized:
            P.add("ga_q_ggl1", rq[:, :, None], L.cols("ggl")[1:, None, :])
        for key, node, rv_ in (("rest_start", 0, self.rest_v[0]), ("rest_end", N - 1, self.rest_v[1])):
            if key in self.rows:
                entries.append((key, self.rows.rows(key), L.cols("v")[node, rv_], 1.0))
        for name, r, cc, val in entries:
            P.add(name, r, cc)
            const[name] = np.broadcast_to(val, r.shape).ravel()

    def residual(
        self,
        z: dict[str, np.ndarray],
        data: NLPData,
        c: np.ndarray,
        ggl: np.ndarray | None,
        x: np.ndarray | None = None,
    ) -> None:
        """Write the rows' residuals into ``c`` (``ggl``: the GGL correction, or None;
        ``x``: the stored iterate ``z`` views, for the compiled path)."""
        row = self.rows.slices
        if "start" in row:
            c[row["start"]] = z["a"][0] - z["qdd"][0]
        if self.compiled and x is not None:
            L, s = self.layout, self.scheme
            out = c[row["ga"]]
            native.ga_residual(
                np.ascontiguousarray(x).reshape(L.N, L.nxs),
                L.nv,
                self.offsets,
                self.coefficients,
                s.alpha_m,
                s.alpha_f,
                out,
            )
            if ggl is not None:
                out.reshape(L.N - 1, 3, L.nv)[:, 1] -= ggl
        else:
            c[row["ga"]] = self.ga_residual(z, ggl).ravel()
        if "rest_start" in row:
            c[row["rest_start"]] = z["v"][0, self.rest_v[0]]
        if "rest_end" in row:
            c[row["rest_end"]] = z["v"][-1, self.rest_v[1]]

    def ga_residual(self, z: dict[str, np.ndarray], ggl: np.ndarray | None = None) -> np.ndarray:
        """The generalized-α residuals of every interval, shape (N − 1, 3, nv)."""
        s = self.scheme
        va0, va1, qv0, qa0, qa1 = self._columns()
        q, v, qdd, a = z["q"], z["v"], z["qdd"], z["a"]
        rv = v[1:] - v[:-1] - va0 * a[:-1] - va1 * a[1:]
        if self.layout.euclidean:
            dq = q[1:] - q[:-1]
        else:
            model = self.system.model
            dq = np.array([pin.difference(model, q[k], q[k + 1]) for k in range(self.layout.N - 1)])
        rq = dq - qv0 * v[:-1] - qa0 * a[:-1] - qa1 * a[1:]
        if ggl is not None:
            rq = rq - ggl
        ra = (1 - s.alpha_m) * a[1:] + s.alpha_m * a[:-1] - (1 - s.alpha_f) * qdd[1:] - s.alpha_f * qdd[:-1]
        return np.stack([rv, rq, ra], axis=1)

    def jacobian(self, z: dict[str, np.ndarray], data: NLPData, P: Pattern) -> None:
        """Write the evaluated Jacobian values (the position rows' q- and ν-entries)."""
        if self.const_q:
            return
        J, sl = data.jac, P.slices
        N, nv = self.layout.N, self.layout.nv
        J0 = np.empty((N - 1, nv, nv))
        J1 = np.empty((N - 1, nv, nv))
        if self.layout.euclidean:
            J0[:] = -np.eye(nv)
            J1[:] = np.eye(nv)
        else:
            model = self.system.model
            for k in range(N - 1):
                J0[k] = pin.dDifference(model, z["q"][k], z["q"][k + 1], pin.ARG0)
                J1[k] = pin.dDifference(model, z["q"][k], z["q"][k + 1], pin.ARG1)
        if self.stabilized:
            J1 -= data.Hggl[1:]  # ∂(J_yᵀ ν)/∂q at q_{k+1}
            J[sl["ga_q_ggl1"]] = (-data.Jy[1:].transpose(0, 2, 1)).ravel()
        J[sl["ga_q0"]] = J0.ravel()
        J[sl["ga_q1"]] = J1.ravel()
