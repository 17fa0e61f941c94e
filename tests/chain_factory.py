"""Planar elastic chains for tests: ``n`` homogeneous links in the horizontal plane, joint 1
driven, joints 2..n passive spring-dampers, the tip's y on a line (the class of
``robots/chain7_elastic``; import as ``from chain_factory import write_chain``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Chain:
    """One chain and its task.

    Attributes:
        links: number of links (joint 1 driven, the others elastic).
        stiffness: spring constant of each passive joint [N m/rad].
        damping: damper constant of each passive joint [N m s/rad].
        line: the tip's travel along y [m] during the motion.
        motion, pre, post: durations [s] of the motion and of the pre- and post-actuation.
        nodes: the task's (starting) grid.
        length: link length [m]; mass: link mass [kg].
    """

    links: int
    stiffness: float
    damping: float
    line: float = 0.2
    motion: float = 1.0
    pre: float = 0.5
    post: float = 0.5
    nodes: int = 100
    length: float = 0.2
    mass: float = 0.5

    @property
    def name(self) -> str:
        return f"chain{self.links}_c{self.stiffness:g}_d{self.damping:g}"


def _urdf(ch: Chain) -> str:
    i_t = ch.mass * ch.length**2 / 12.0  # slender rod about its centre, transverse
    i_a = ch.mass * 0.01**2 / 2.0  # axial: only keeps the tensor physical
    out = ['<?xml version="1.0"?>', f'<robot name="{ch.name}">', '  <link name="world"/>']
    for i in range(1, ch.links + 1):
        parent = "world" if i == 1 else f"link{i - 1}"
        x = 0.0 if i == 1 else ch.length
        out.append(
            f'  <link name="link{i}"><inertial><origin xyz="{ch.length / 2} 0 0"/>'
            f'<mass value="{ch.mass}"/><inertia ixx="{i_a:.9g}" ixy="0" ixz="0" '
            f'iyy="{i_t:.9g}" iyz="0" izz="{i_t:.9g}"/></inertial></link>'
        )
        out.append(
            f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="-3.1416" upper="3.1416" effort="1000" velocity="50"/></joint>'
        )
    out += [
        '  <link name="tip"/>',
        f'  <joint name="tip_fixed" type="fixed"><parent link="link{ch.links}"/>'
        f'<child link="tip"/><origin xyz="{ch.length} 0 0"/></joint>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def write_chain(folder: Path, ch: Chain) -> Path:
    """Write ``robot.urdf``, ``system.yaml`` and ``task.yaml`` of ``ch`` into ``folder``
    (created); returns the task file."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.urdf").write_text(_urdf(ch))
    passive = [f"joint{i}" for i in range(2, ch.links + 1)]
    system = [
        f"name: {ch.name}",
        "urdf: robot.urdf",
        "gravity: [0.0, 0.0, 0.0]",
        "plane: xy",
        "actuated: [joint1]",
        "passive:",
        *(f"  {j}: {{stiffness: {ch.stiffness}, damping: {ch.damping}, rest: 0.0}}" for j in passive),
        "outputs:",
        "  tip: {frame: tip, components: [y]}",
    ]
    (folder / "system.yaml").write_text("\n".join(system) + "\n")
    task = [
        f"name: {ch.name}_line",
        "system: system.yaml",
        f"horizon: {{pre: {ch.pre}, motion: {ch.motion}, post: {ch.post}, nodes: {ch.nodes}}}",
        "time_law: quintic",
        "paths:",
        f"  tip: {{type: line, start: [0.0], end: [{ch.line}]}}",
        "objective:",
        f"  - {{type: passive_motion, joints: [{', '.join(passive)}], weight: 1.0}}",
        "scheme: {type: generalized-alpha, rho_inf: 0.5}",
        "regularization: {control: 1.0e-8, consistent_start: true}",
    ]
    path = folder / "task.yaml"
    path.write_text("\n".join(task) + "\n")
    return path
