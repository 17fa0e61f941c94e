"""Generator of a flexible-link test system: a cart carrying a flexible beam.

The beam is a chain of ``n`` rigid segments joined by ``n`` passive revolute joints
with torsional springs (the first one at the clamp on the cart), the lumped-parameter
model of an Euler–Bernoulli beam: a segment of length ``ℓ = L/n`` gets the joint
stiffness ``c = EI/ℓ``, mass ``m/n`` and the inertia of a homogeneous rod about its centre,
``(m/n) ℓ²/12``. The machine lies in the horizontal plane (no gravity), the beam hanging
towards −y at rest. One actuator (the cart force), one output (the tip's x): translating
the base of a flexible beam while prescribing its non-collocated tip is the classic
non-minimum-phase case, so the task has pre- and post-actuation phases.

:func:`write_flexible_link` writes ``robot.urdf``, ``system.yaml`` and ``task.yaml`` into
a folder; ``ffplanner plan <folder>/task.yaml`` solves it. The DOF count is ``n + 1``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError

_log = logging.getLogger(__name__)

N_MIN, N_MAX = 1, 64


@dataclass(frozen=True)
class FlexibleLink:
    """Parameters of the generated system and task (SI units).

    Attributes:
        segments: number of rigid segments ``n`` (= number of elastic joints).
        length: beam length L [m]; mass: beam mass [kg]; stiffness: bending stiffness EI [N m²].
        damping: joint damping as a fraction of the joint stiffness [s] (``d = damping · c``).
        cart_mass: [kg].
        stroke: the tip moves from ``-stroke/2`` to ``+stroke/2`` along x [m].
        pre, motion, post: horizon phases [s]; nodes: time nodes N; rho_inf: ρ∞.
    """

    segments: int
    length: float = 1.0
    mass: float = 1.0
    stiffness: float = 10.0
    damping: float = 0.01
    cart_mass: float = 1.0
    stroke: float = 1.0
    pre: float = 0.5
    motion: float = 1.0
    post: float = 0.5
    nodes: int = 100
    rho_inf: float = 0.5

    def __post_init__(self) -> None:
        n = self.segments
        if isinstance(n, bool) or not isinstance(n, int) or not N_MIN <= n <= N_MAX:
            raise ConfigError(f"got {n!r}", field="segments",
                              expected=f"an integer in [{N_MIN}, {N_MAX}]")
        for name in ("length", "mass", "stiffness", "cart_mass", "stroke", "motion"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"got {getattr(self, name)!r}", field=name,
                                  expected="a number > 0")
        for name in ("damping", "pre", "post"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"got {getattr(self, name)!r}", field=name,
                                  expected="a number >= 0")
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, int) or self.nodes < 3:
            raise ConfigError(f"got {self.nodes!r}", field="nodes", expected="an integer >= 3")

    @property
    def segment_length(self) -> float:
        return self.length / self.segments

    @property
    def joint_stiffness(self) -> float:
        """``c = EI / ℓ`` [N m/rad]."""
        return self.stiffness / self.segment_length

    @property
    def joint_names(self) -> list[str]:
        return [f"flex{i + 1}" for i in range(self.segments)]


def _inertial(mass: float, izz: float, com_y: float) -> str:
    small = max(izz * 1e-3, 1e-9)
    return (f'    <inertial>\n      <origin xyz="0 {com_y:.12g} 0" rpy="0 0 0"/>\n'
            f'      <mass value="{mass:.12g}"/>\n'
            f'      <inertia ixx="{izz:.12g}" ixy="0" ixz="0" iyy="{small:.12g}" iyz="0" '
            f'izz="{izz:.12g}"/>\n    </inertial>\n')


def urdf(p: FlexibleLink) -> str:
    """The URDF text of the cart + beam."""
    ell = p.segment_length
    ms = p.mass / p.segments
    izz = ms * ell**2 / 12.0
    out = [f'<?xml version="1.0"?>\n<!-- Flexible link: cart + {p.segments} rigid segments with '
           f'torsional springs (ffplanner.flexible). Horizontal plane. -->\n'
           f'<robot name="flexible_link_{p.segments}">\n  <link name="world"/>\n'
           '  <link name="cart">\n' + _inertial(p.cart_mass, 0.01, 0.0) + '  </link>\n'
           '  <joint name="cart_x" type="prismatic">\n    <parent link="world"/><child link="cart"/>\n'
           '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
           '    <limit lower="-10" upper="10" effort="1000" velocity="10"/>\n  </joint>\n']
    parent = "cart"
    for i, jname in enumerate(p.joint_names):
        link = f"seg{i + 1}"
        oy = 0.0 if i == 0 else -ell
        out.append(f'  <link name="{link}">\n' + _inertial(ms, izz, -ell / 2)
                   + f'    <visual>\n      <origin xyz="0 {-ell / 2:.12g} 0" rpy="1.5707963 0 0"/>\n'
                   f'      <geometry><cylinder radius="0.01" length="{ell:.12g}"/></geometry>\n'
                   '    </visual>\n  </link>\n'
                   f'  <joint name="{jname}" type="revolute">\n'
                   f'    <parent link="{parent}"/><child link="{link}"/>\n'
                   f'    <origin xyz="0 {oy:.12g} 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n'
                   '    <limit lower="-3.1416" upper="3.1416" effort="0" velocity="100"/>\n'
                   '  </joint>\n')
        parent = link
    out.append(f'  <link name="tip"/>\n  <joint name="tip_fixed" type="fixed">\n'
               f'    <parent link="{parent}"/><child link="tip"/>\n'
               f'    <origin xyz="0 {-ell:.12g} 0" rpy="0 0 0"/>\n  </joint>\n</robot>\n')
    return "".join(out)


def system_yaml(p: FlexibleLink) -> str:
    c = p.joint_stiffness
    d = p.damping * c
    lines = [f"# Flexible link, n = {p.segments} segments (ffplanner.flexible): EI = "
             f"{p.stiffness:g} N m^2, L = {p.length:g} m, m = {p.mass:g} kg.",
             f"name: flexible_link_{p.segments}", "urdf: robot.urdf",
             "gravity: [0.0, 0.0, 0.0]", "plane: xy", "actuated: [cart_x]", "passive:"]
    lines += [f"  {j}: {{stiffness: {c:.12g}, damping: {d:.12g}, rest: 0.0}}"
              for j in p.joint_names]
    lines += ["outputs:", "  tip: {frame: tip, components: [x]}", ""]
    return "\n".join(lines)


def task_yaml(p: FlexibleLink) -> str:
    a = p.stroke / 2
    return "\n".join([
        f"# Tip of the flexible link (n = {p.segments}) from x = {-a:g} m to {a:g} m.",
        f"name: flexible_link_{p.segments}", "system: system.yaml",
        f"horizon: {{pre: {p.pre:g}, motion: {p.motion:g}, post: {p.post:g}, nodes: {p.nodes}}}",
        "time_law: quintic", "paths:",
        f"  tip: {{type: line, start: [{-a:g}], end: [{a:g}]}}",
        "objective:", "  - {type: passive_motion, weight: 1.0}",
        f"scheme: {{type: generalized-alpha, rho_inf: {p.rho_inf:g}}}",
        "formulation: minimal", "regularization: {control: 1.0e-8, consistent_start: true}",
        "solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}", ""])


def write_flexible_link(folder: str | Path, segments: int, **params) -> Path:
    """Write ``robot.urdf``, ``system.yaml`` and ``task.yaml`` of an ``n``-segment flexible
    link into ``folder`` (created). Returns the path of ``task.yaml``.

    Raises:
        ConfigError: on an invalid parameter.
    """
    p = FlexibleLink(segments, **params)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (("robot.urdf", urdf(p)), ("system.yaml", system_yaml(p)),
                       ("task.yaml", task_yaml(p))):
        tmp = folder / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(folder / name)
    _log.info("flexible link n=%d written to %s", segments, folder)
    return folder / "task.yaml"
