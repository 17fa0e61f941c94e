"""The solvers of the serial task behind one small interface, and their registry.

A :class:`Peer` is made for one grid size ``nodes``; :meth:`Peer.build` does the
one-time work a user would reuse over solves (code generation and compilation,
``nlpsol``) and returns its timings; :meth:`Peer.solve` solves once from the same cold
start and returns a :class:`~benchmarks.common.Sample`. Peers whose packages are not
installed say so through :meth:`Peer.missing` and are skipped by the harness.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from typing import ClassVar

from benchmarks.common import Sample


class Peer(ABC):
    """One solver of the serial task at ``nodes`` grid points."""

    #: registry key and the name used in reports
    name: ClassVar[str]
    #: one line for tables
    label: ClassVar[str]

    def __init__(self, nodes: int) -> None:
        if nodes < 3:
            raise ValueError(f"nodes must be >= 3, got {nodes}")
        self.nodes = int(nodes)

    @classmethod
    def missing(cls) -> str | None:
        """Why this peer cannot run here (with the install command), or ``None``."""
        return None

    @abstractmethod
    def build(self) -> dict[str, float]:
        """The one-time work; its timings [s], ``build_s`` the total."""

    @abstractmethod
    def solve(self) -> Sample:
        """One solve from the cold start (the guess is set anew every time)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release what :meth:`build` made (temporary folders)."""


#: name -> "module:class", imported on first use (each backend's imports stay lazy)
_REGISTRY: dict[str, str] = {
    "ffplanner": "benchmarks.peers.ffplanner_solver:FFPlanner",
    "acados": "benchmarks.peers.acados_sqp:AcadosSQP",
    "casadi_sx": "benchmarks.peers.casadi_ipopt:CasadiIpopt",
    "ipopt_ffnlp": "benchmarks.peers.ffnlp_ipopt:FFNlpIpopt",
}
NAMES: tuple[str, ...] = tuple(_REGISTRY)


def get(name: str) -> type[Peer]:
    """The peer class registered as ``name``."""
    try:
        module, cls = _REGISTRY[name].split(":")
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; known: {', '.join(NAMES)}") from None
    peer = getattr(importlib.import_module(module), cls)
    if not (isinstance(peer, type) and issubclass(peer, Peer)):
        raise TypeError(f"{_REGISTRY[name]} is not a Peer")
    return peer


def available(names: tuple[str, ...]) -> tuple[tuple[str, ...], dict[str, str]]:
    """``names`` split into those that run here and ``{name: reason}`` for the rest."""
    ok, skipped = [], {}
    for n in names:
        reason = get(n).missing()
        if reason is None:
            ok.append(n)
        else:
            skipped[n] = reason
    return tuple(ok), skipped
