"""The generalized-α time-integration scheme (Chung & Hulbert 1993) as used in Eq. (13)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffplanner.errors import ConfigError


@dataclass(frozen=True)
class GeneralizedAlpha:
    """Generalized-α parameters from the spectral radius at infinite frequency ``ρ∞``.

    ``α_m = (2ρ∞ − 1)/(ρ∞ + 1)``, ``α_f = ρ∞/(ρ∞ + 1)``, ``γ = ½ + α_f − α_m``,
    ``β = (γ + ½)²/4``. ``ρ∞ = 1`` is the trapezoidal (average-acceleration) rule,
    ``ρ∞ = 0`` the most damped member. Second-order accurate for every ``ρ∞ ∈ [0, 1]``.
    """

    rho_inf: float = 0.5

    def __post_init__(self) -> None:
        r = self.rho_inf
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 <= r <= 1.0:
            raise ConfigError(f"got {r!r}", field="scheme.rho_inf", expected="a number in [0, 1]")

    @property
    def alpha_m(self) -> float:
        return (2.0 * self.rho_inf - 1.0) / (self.rho_inf + 1.0)

    @property
    def alpha_f(self) -> float:
        return self.rho_inf / (self.rho_inf + 1.0)

    @property
    def gamma(self) -> float:
        return 0.5 + self.alpha_f - self.alpha_m

    @property
    def beta(self) -> float:
        return 0.25 * (self.gamma + 0.5) ** 2

    def gammas(self, h: np.ndarray) -> np.ndarray:
        """The velocity weight ``γ_k`` of every interval of a grid with steps ``h`` [s].

        The pseudo-acceleration ``a_k`` approximates ``q̈`` at ``t_k + δ_k``; with the
        recursion of Eq. (13), ``δ_{k+1} = ((α_m − α_f) h_k − α_m δ_k) / (1 − α_m)``, and
        ``v_{k+1} − v_k = h_k ((1 − γ_k) a_k + γ_k a_{k+1})`` is second order when it
        averages ``q̈`` at the interval's midpoint: ``γ_k = (h_k/2 − δ_k) / (h_k + δ_{k+1} −
        δ_k)``. On a uniform grid, started in the steady state ``δ_0 = (α_m − α_f) h_0``,
        this is the constant :attr:`gamma`; on a graded grid it keeps the scheme second
        order where the step changes (docs/accuracy.md)."""
        h = np.asarray(h, dtype=float)
        am, af = self.alpha_m, self.alpha_f
        delta = np.empty(len(h) + 1)
        delta[0] = (am - af) * h[0]
        for k, hk in enumerate(h):
            delta[k + 1] = ((am - af) * hk - am * delta[k]) / (1 - am)
        g = (0.5 * h - delta[:-1]) / (h + delta[1:] - delta[:-1])
        # on uniform grids exactly the constant (no rounding differences from it)
        return np.where(np.abs(g - self.gamma) <= 1e-12, self.gamma, g)

    def pseudo_accelerations(self, qdd, a0=None):
        """The pseudo-accelerations ``a_k`` that the recursion gives for accelerations
        ``qdd`` (shape (N, nv)), starting from ``a_0 = qdd_0`` unless ``a0`` is given."""
        import numpy as np

        qdd = np.asarray(qdd, dtype=float)
        a = np.empty_like(qdd)
        a[0] = qdd[0] if a0 is None else a0
        am, af = self.alpha_m, self.alpha_f
        for k in range(len(qdd) - 1):
            a[k + 1] = (-am * a[k] + (1 - af) * qdd[k + 1] + af * qdd[k]) / (1 - am)
        return a
