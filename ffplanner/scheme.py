"""The generalized-α time-integration scheme (Chung & Hulbert 1993) as used in Eq. (13)."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ConfigError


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
