"""Generator of flexible-link test systems: a beam on a cart or on a rotary hub.

The beam (length L, mass m, bending stiffness EI) is lumped by the rigid finite element
method (RFEM; Wittbrodt, Adamiec-Wójcik & Wojciech, *Dynamics of Flexible Multibody
Systems: Rigid Finite Element Method*, Springer 2006, ch. 2): the beam is divided into
``n`` primary segments of length ``ℓ = L/n``; one spring-damper element per segment sits
at the segment's middle with the segment's bending stiffness ``c = EI/ℓ``; the rigid
elements lie between consecutive springs (a half segment at the clamp, rigid with the
base, ``n − 1`` full ones and a half one at the free end) and carry the beam's mass and
rotational inertia (homogeneous rods). The springs' bending energy is then the midpoint
rule of ``∫ M²/(2 EI) dx``, which converges at second order.

At a clamp the midpoint rule's leading error, ``(ℓ²/24) [f′(L) − f′(0)]`` by the
Euler–Maclaurin formula, does not vanish (``f′(L) = 0`` at a free end since ``M = M′ = 0``
there, but ``f′(0) ≠ 0`` at a clamp); moving the first spring towards the clamp by
``ℓ/24`` cancels it (``end_correction``, the default). The derivation and the measured
frequencies are in docs/flexible.md.

Bending is in the base's plane (``bending="planar"``, one revolute spring per element
joint about z, the machine in the horizontal plane) or in two planes
(``bending="spatial"``: two revolute springs about z and x per element joint). Damping is
Rayleigh stiffness-proportional, ``d = β c`` per spring, ``β`` given directly
(``damping`` [s]) or chosen so that the first flexible mode of the generated system has
the damping ratio ``damping_ratio`` (``β = 2 ζ / ω₁``).

Two bases: ``base="cart"`` (a prismatic cart along x carrying the clamped beam, the
actuator the cart force) and ``base="hub"`` (a rotary hub about z with inertia
``hub_inertia``, the actuator the hub torque). The beam hangs towards −y at rest; the
output is the tip's x, which for the hub is the tip's arc position ``L θ + w(L)`` to first
order. Prescribing the non-collocated tip is the classic non-minimum-phase case, so the
task has pre- and post-actuation phases.

:func:`write_flexible_link` writes ``robot.urdf``, ``system.yaml`` and ``task.yaml`` into
a folder; ``ffplanner plan <folder>/task.yaml`` solves it. The DOF count is ``n + 1``
(planar) or ``2 n + 1`` (spatial).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy.linalg as sla

from ffplanner.config import check_number
from ffplanner.errors import ConfigError

_log = logging.getLogger(__name__)

N_MIN, N_MAX = 1, 64
BASES = ("cart", "hub")
BENDING = ("planar", "spatial")
# the Euler–Maclaurin clamp correction of the midpoint rule: first spring ℓ/24 closer
END_SHIFT = 1.0 / 24.0
# generated element joints: flex<i>[_z|_x] here, <link>_flex<i>[a|b] from flexible_urdf
_JOINT_RE = re.compile(r"^(?:.+_)?flex(\d+)(_[zx]|[ab])?$")


@dataclass(frozen=True)
class FlexibleLink:
    """Parameters of the generated system and task (SI units).

    Attributes:
        segments: number of primary segments ``n`` (= element joints along the beam).
        length: beam length L [m]; mass: beam mass [kg]; stiffness: bending stiffness EI [N m²].
        damping: Rayleigh stiffness-proportional coefficient β [s] (``d = β c`` per spring);
            ignored when ``damping_ratio`` is given.
        damping_ratio: modal damping ratio ζ [-] of the first flexible mode, or ``None``.
        cart_mass: cart mass [kg] (``base="cart"``).
        base: ``"cart"`` (prismatic, force) or ``"hub"`` (revolute about z, torque).
        hub_inertia: hub moment of inertia about its axis [kg m²] (``base="hub"``).
        bending: ``"planar"`` (one spring per element joint) or ``"spatial"`` (two).
        end_correction: move the clamp-side spring by ``ℓ/24`` (see the module docstring).
        stroke: the tip moves from ``-stroke/2`` to ``+stroke/2`` along x [m].
        pre, motion, post: horizon phases [s]; nodes: time nodes N; rho_inf: ρ∞.
        name: the system's and task's name (default ``flexible_link_<n>``).
    """

    segments: int
    length: float = 1.0
    mass: float = 1.0
    stiffness: float = 10.0
    damping: float = 0.01
    damping_ratio: float | None = None
    cart_mass: float = 1.0
    base: str = "cart"
    hub_inertia: float = 0.1
    bending: str = "planar"
    end_correction: bool = True
    stroke: float = 1.0
    pre: float = 0.5
    motion: float = 1.0
    post: float = 0.5
    nodes: int = 100
    rho_inf: float = 0.5
    name: str | None = None

    def __post_init__(self) -> None:
        check_number(self.segments, None, "segments", low=N_MIN, high=N_MAX, integer=True)
        for name in ("length", "mass", "stiffness", "cart_mass", "stroke", "motion"):
            check_number(getattr(self, name), None, name, low=0.0, low_open=True)
        for name in ("damping", "pre", "post", "hub_inertia"):
            check_number(getattr(self, name), None, name, low=0.0)
        z = self.damping_ratio
        if z is not None and check_number(z, None, "damping_ratio", low=0.0, high=1.0) == 1.0:
            # ζ = 1 is the critical damping of the first mode, not an underdamped beam
            raise ConfigError(f"got {z!r}", field="damping_ratio", expected="a number in [0, 1) or None")
        if self.base not in BASES:
            raise ConfigError(f"got {self.base!r}", field="base", expected=" or ".join(BASES))
        if self.bending not in BENDING:
            raise ConfigError(f"got {self.bending!r}", field="bending", expected=" or ".join(BENDING))
        if self.name is not None and not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", str(self.name)):
            raise ConfigError(
                f"got {self.name!r}", field="name", expected="letters, digits, '_', '.', '-' (at most 64)"
            )
        check_number(self.nodes, None, "nodes", low=3, integer=True)

    @property
    def label(self) -> str:
        return self.name or f"flexible_link_{self.segments}"

    @property
    def segment_length(self) -> float:
        """``ℓ = L / n`` [m]."""
        return self.length / self.segments

    @property
    def joint_stiffness(self) -> float:
        """``c = EI / ℓ`` [N m/rad], the same for every spring."""
        return self.stiffness / self.segment_length

    @property
    def spring_positions(self) -> np.ndarray:
        """Arc-length positions of the element joints from the clamp [m], shape (n,)."""
        ell = self.segment_length
        s = (np.arange(self.segments) + 0.5) * ell
        if self.end_correction:
            s[0] -= END_SHIFT * ell
        return s

    @property
    def base_joint(self) -> str:
        return "cart_x" if self.base == "cart" else "hub"

    @property
    def joint_names(self) -> list[str]:
        """The elastic joints from clamp to tip (``flex<i>``, or ``flex<i>_z``,
        ``flex<i>_x`` for spatial bending)."""
        if self.bending == "planar":
            return [f"flex{i + 1}" for i in range(self.segments)]
        return [f"flex{i + 1}{a}" for i in range(self.segments) for a in ("_z", "_x")]

    @property
    def rayleigh_beta(self) -> float:
        """β [s] of ``d = β c``: ``damping``, or ``2 ζ / ω₁`` with ω₁ [rad/s] the first
        flexible natural frequency of the generated (undamped) system."""
        if self.damping_ratio is None:
            return self.damping
        return 2.0 * self.damping_ratio / float(natural_frequencies(self)[0])

    @property
    def joint_damping(self) -> float:
        """``d = β c`` [N m s/rad]."""
        return self.rayleigh_beta * self.joint_stiffness


def beam_joints(system) -> list[str]:
    """The generated elastic joints of ``system`` in beam order (clamp to tip), or ``[]``
    when it has none (joints named ``flex<i>``, ``flex<i>_z|x`` by this generator,
    ``<link>_flex<i>[a|b]`` by :mod:`ffplanner.model.flexible_urdf`)."""
    found = []
    for j in system.joint_names:
        m = _JOINT_RE.match(j)
        if m:
            found.append((int(m.group(1)), m.group(2) in ("_x", "b"), j))
    return [j for _, _, j in sorted(found)]


def beam_segments(system) -> int:
    """The number of elements of the generated beam in ``system`` (0 if none)."""
    matches = [_JOINT_RE.match(j) for j in beam_joints(system)]
    return max((int(m.group(1)) for m in matches if m), default=0)


def _inertial(mass: float, ixx: float, izz: float, com_y: float) -> str:
    # the rods' axial inertia is tiny but kept positive so every body is physical
    small = max(max(ixx, izz) * 1e-3, 1e-9)
    return (
        f'    <inertial>\n      <origin xyz="0 {com_y:.12g} 0" rpy="0 0 0"/>\n'
        f'      <mass value="{mass:.12g}"/>\n'
        f'      <inertia ixx="{ixx:.12g}" ixy="0" ixz="0" iyy="{small:.12g}" iyz="0" '
        f'izz="{izz:.12g}"/>\n    </inertial>\n'
    )


def _rod(mass: float, length: float) -> str:
    """Inertial of a homogeneous rod from the link origin towards −y."""
    i = mass * length**2 / 12.0
    return _inertial(mass, i, i, -length / 2)


def _visual(length: float) -> str:
    return (
        f'    <visual>\n      <origin xyz="0 {-length / 2:.12g} 0" rpy="1.5707963 0 0"/>\n'
        f'      <geometry><cylinder radius="0.01" length="{length:.12g}"/></geometry>\n'
        "    </visual>\n"
    )


def _joint(name: str, parent: str, child: str, oy: float, axis: str) -> str:
    return (
        f'  <joint name="{name}" type="revolute">\n'
        f'    <parent link="{parent}"/><child link="{child}"/>\n'
        f'    <origin xyz="0 {oy:.12g} 0" rpy="0 0 0"/>\n    <axis xyz="{axis}"/>\n'
        '    <limit lower="-3.1416" upper="3.1416" effort="0" velocity="100"/>\n'
        "  </joint>\n"
    )


def urdf(p: FlexibleLink) -> str:
    """The URDF text of the base + beam (beam along −y from the base origin)."""
    s = p.spring_positions
    ends = np.append(s[1:], p.length)
    rho = p.mass / p.length
    out = [
        f'<?xml version="1.0"?>\n<!-- Flexible link: {p.base} + beam, {p.segments} rigid '
        f"finite elements ({p.bending} bending; ffplanner.model.flexible). -->\n"
        f'<robot name="flexible_link_{p.segments}">\n  <link name="world"/>\n'
    ]
    if p.base == "cart":
        out.append(
            '  <link name="cart">\n'
            + _inertial(p.cart_mass, 0.01, 0.01, 0.0)
            + '  </link>\n  <joint name="cart_x" type="prismatic">\n'
            '    <parent link="world"/><child link="cart"/>\n'
            '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
            '    <limit lower="-10" upper="10" effort="1000" velocity="10"/>\n'
            "  </joint>\n"
        )
        base = "cart"
    else:
        # the hub's mass sits on its axis: only its inertia about z matters; without
        # inertia the hub is a massless pin (the clamp stub gives the body its mass)
        hub = _inertial(1.0, p.hub_inertia, p.hub_inertia, 0.0) if p.hub_inertia > 0 else ""
        out.append(
            '  <link name="hub_link">\n' + hub + '  </link>\n  <joint name="hub" type="revolute">\n'
            '    <parent link="world"/><child link="hub_link"/>\n'
            '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="0 0 1"/>\n'
            '    <limit lower="-3.1416" upper="3.1416" effort="1000" velocity="100"/>\n'
            "  </joint>\n"
        )
        base = "hub_link"
    # the beam between the clamp and the first spring is rigid with the base
    out.append(
        '  <link name="clamp">\n'
        + _rod(rho * s[0], s[0])
        + _visual(s[0])
        + '  </link>\n  <joint name="clamp_fixed" type="fixed">\n'
        f'    <parent link="{base}"/><child link="clamp"/>\n'
        '    <origin xyz="0 0 0" rpy="0 0 0"/>\n  </joint>\n'
    )
    parent, prev = base, 0.0
    for i in range(p.segments):
        link, length = f"seg{i + 1}", float(ends[i] - s[i])
        oy = -(s[i] - prev)
        if p.bending == "planar":
            out.append(_joint(f"flex{i + 1}", parent, link, oy, "0 0 1"))
        else:
            out.append(
                f'  <link name="{link}_z"/>\n'
                + _joint(f"flex{i + 1}_z", parent, f"{link}_z", oy, "0 0 1")
                + _joint(f"flex{i + 1}_x", f"{link}_z", link, 0.0, "1 0 0")
            )
        out.append(f'  <link name="{link}">\n' + _rod(rho * length, length) + _visual(length) + "  </link>\n")
        parent, prev = link, float(s[i])
    out.append(
        f'  <link name="tip"/>\n  <joint name="tip_fixed" type="fixed">\n'
        f'    <parent link="{parent}"/><child link="tip"/>\n'
        f'    <origin xyz="0 {-(p.length - prev):.12g} 0" rpy="0 0 0"/>\n'
        "  </joint>\n</robot>\n"
    )
    return "".join(out)


def linear_model(p: FlexibleLink) -> tuple[np.ndarray, np.ndarray]:
    """Mass matrix (CRBA) and spring matrix of the generated system at the straight
    configuration, ``(M, K)``, each (nv, nv) in Pinocchio's velocity order (the base joint
    first, it has no spring)."""
    model = pin.buildModelFromXML(urdf(p))
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    k = np.zeros(model.nv)
    for j in p.joint_names:
        k[model.joints[model.getJointId(j)].idx_v] = p.joint_stiffness
    return M, np.diag(k)


def natural_frequencies(p: FlexibleLink) -> np.ndarray:
    """The generated system's flexible natural frequencies [rad/s], ascending (the base's
    rigid-body mode left out)."""
    M, K = linear_model(p)
    w2 = sla.eigh(K, M, eigvals_only=True)
    w2 = w2[w2 > 1e-9 * max(1.0, float(np.max(w2)))]
    return np.sqrt(w2)


def system_yaml(p: FlexibleLink) -> str:
    c, d = p.joint_stiffness, p.joint_damping
    lines = [
        f"# Flexible link, n = {p.segments} rigid finite elements (ffplanner.model.flexible): "
        f"EI = {p.stiffness:g} N m^2, L = {p.length:g} m, m = {p.mass:g} kg, base "
        f"{p.base}, {p.bending} bending, beta = {p.rayleigh_beta:.6g} s.",
        f"name: {p.label}",
        "urdf: robot.urdf",
        "gravity: [0.0, 0.0, 0.0]",
    ]
    if p.bending == "planar":
        lines.append("plane: xy")
    lines += [f"actuated: [{p.base_joint}]", "passive:"]
    lines += [f"  {j}: {{stiffness: {c:.12g}, damping: {d:.12g}, rest: 0.0}}" for j in p.joint_names]
    lines += ["outputs:", "  tip: {frame: tip, components: [x]}", ""]
    return "\n".join(lines)


def task_yaml(p: FlexibleLink) -> str:
    a = p.stroke / 2
    return "\n".join(
        [
            f"# Tip of the flexible link (n = {p.segments}) from x = {-a:g} m to {a:g} m.",
            f"name: {p.label}",
            "system: system.yaml",
            f"horizon: {{pre: {p.pre:g}, motion: {p.motion:g}, post: {p.post:g}, nodes: {p.nodes}}}",
            "time_law: quintic",
            "paths:",
            f"  tip: {{type: line, start: [{-a:g}], end: [{a:g}]}}",
            "objective:",
            "  - {type: passive_motion, weight: 1.0}",
            f"scheme: {{type: generalized-alpha, rho_inf: {p.rho_inf:g}}}",
            "formulation: minimal",
            "regularization: {control: 1.0e-8, consistent_start: true}",
            "solver: {max_iterations: 50, tol_constraint: 1.0e-10, tol_stationarity: 1.0e-7}",
            "",
        ]
    )


def write_flexible_link(folder: str | Path, segments: int, **params) -> Path:
    """Write ``robot.urdf``, ``system.yaml`` and ``task.yaml`` of an ``n``-segment flexible
    link into ``folder`` (created). ``params`` are :class:`FlexibleLink` fields. Returns the
    path of ``task.yaml``.

    Raises:
        ConfigError: on an invalid parameter.
    """
    try:
        p = FlexibleLink(segments, **params)
    except TypeError as exc:
        raise ConfigError(
            str(exc), field="params", expected="fields of ffplanner.model.flexible.FlexibleLink"
        ) from None
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (("robot.urdf", urdf(p)), ("system.yaml", system_yaml(p)), ("task.yaml", task_yaml(p))):
        tmp = folder / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(folder / name)
    _log.info("flexible link n=%d written to %s", segments, folder)
    return folder / "task.yaml"
