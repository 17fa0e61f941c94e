"""The servo-constraint rows, Eq. (3): ``y(q_k) − y_d(t_k) = 0`` at every node; with the
stabilized (index-2, GGL) variant also ``J_y(q_k) v_k = ẏ_d(t_k)`` and ``ν_1 = 0``
(the correction ``J_y(q_{k+1})ᵀ ν_{k+1}`` itself sits in the scheme's position rows)."""

from __future__ import annotations

import numpy as np

from ffplanner.transcription.data import NLPData
from ffplanner.transcription.layout import NodeLayout, RowLayout
from ffplanner.transcription.pattern import Pattern


class ServoRows:
    """Rows ``servo`` (N × ny) and, stabilized, ``servo_v`` (N × ny) and ``start_ggl`` (ny)."""

    def __init__(self, system, layout: NodeLayout, rows: RowLayout, y_des, yd_des, stabilized: bool) -> None:
        self.system = system
        self.layout = layout
        self.rows = rows
        self.y_des, self.yd_des = y_des, yd_des
        self.stabilized = stabilized

    def pattern(self, P: Pattern, const: dict[str, np.ndarray]) -> None:
        """Add the blocks' Jacobian entries to ``P`` and their constant values to ``const``."""
        L = self.layout
        nv = L.nv
        rs = self.rows.rows("servo")
        P.add("servo_q", rs[:, :, None], L.cols("q", nv)[:, None, :])
        if self.stabilized:
            rsv = self.rows.rows("servo_v")
            P.add("servo_v_q", rsv[:, :, None], L.cols("q", nv)[:, None, :])
            P.add("servo_v_v", rsv[:, :, None], L.cols("v")[:, None, :])
            P.add("start_ggl", self.rows.rows("start_ggl"), L.cols("ggl")[0])
            const["start_ggl"] = np.ones(L.nggl)

    def residual(self, z: dict[str, np.ndarray], data: NLPData, c: np.ndarray) -> None:
        """Write the rows' residuals into ``c`` (outputs from the node evaluation)."""
        row = self.rows.slices
        c[row["servo"]] = (data.Y - self.y_des).ravel()
        if self.stabilized:
            c[row["servo_v"]] = (np.einsum("kij,kj->ki", data.Jy, z["v"]) - self.yd_des).ravel()
            c[row["start_ggl"]] = z["ggl"][0]

    def ggl(self, z: dict[str, np.ndarray], data: NLPData) -> np.ndarray | None:
        """The GGL correction ``J_y(q_{k+1})ᵀ ν_{k+1}`` of every interval (None unless stabilized)."""
        if not self.stabilized:
            return None
        return np.einsum("kij,ki->kj", data.Jy[1:], z["ggl"][1:])

    def jacobian(self, z: dict[str, np.ndarray], data: NLPData, P: Pattern) -> None:
        """Write the rows' Jacobian values into ``data.jac``; stabilized, also
        ``data.dJv`` and ``data.Hggl`` (the scheme's rows use ``Hggl``)."""
        J, s = data.jac, P.slices
        J[s["servo_q"]] = data.Jy.ravel()
        if self.stabilized:
            data.dJv[:], data.Hggl[:] = self.system.output_second_derivatives_all(z["q"], z["v"], z["ggl"])
            J[s["servo_v_v"]] = data.Jy.ravel()
            J[s["servo_v_q"]] = data.dJv.ravel()

    def curvature(self, z: dict[str, np.ndarray], nu: np.ndarray) -> np.ndarray:
        """``∇²(ν_kᵀ y(q_k))`` of every node, shape (N, nv, nv)."""
        return self.system.output_hessians_all(z["q"], nu)
