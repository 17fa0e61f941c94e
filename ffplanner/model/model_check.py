"""Physical validation of a robot model: the URDF as written, and the model built from it.

Pinocchio's URDF parser (urdfdom) reads ``mass="nan"`` as 0 after printing an error,
accepts zero and negative masses, inertias that are not positive definite and zero joint
axes; each of these gave a plan (or a misleading "did not converge" / "out of reach")
instead of an error. :func:`check_urdf` reads the XML itself and refuses, naming the
link or joint and the value:

- every number that is not finite (masses, inertias, origins, axes, limits, dynamics);
- a negative mass; a zero mass with a non-zero inertia;
- a link with positive mass whose inertia is not symmetric positive definite or breaks
  the triangle inequality of the principal moments (``I1 + I2 >= I3``);
- a zero joint axis, joint limits with ``lower > upper``;
- a link that is the child of two joints, or a cycle of joints: a kinematic loop, which
  a URDF (a tree) cannot hold — loops are declared as ``closures`` in the system file;
- a link that is the child of none when another link already is the root.

Massless links: a link without ``<inertial>`` (or with mass 0 and zero inertia) is a
massless frame, as in ROS. It is accepted as long as every movable joint still moves
some mass (the sum over the links it carries is > 0); :func:`check_model` then checks
that the joint-space mass matrix at the neutral configuration is finite and positive
definite, which catches the remaining singular cases (a revolute joint that carries only
a point mass on its axis, say).

The URDFs shipped by example-robot-data (robots by name) are package data, not input:
many of them round inertias below positive definiteness or the triangle inequality,
give a zero mass an inertia, or carry massless finger chains. For them these
"plausibility" findings (inertias, massless chains, a singular mass matrix) are
warnings; the rest (non-finite numbers, negative mass, zero axes, limits, loops) is an
error for every URDF.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ffplanner.errors import ModelError

#: largest URDF read [bytes]; meshes are separate files, a URDF is text of kilobytes
MAX_URDF_BYTES = 16 << 20
#: relative tolerance of the positive-definiteness and triangle-inequality tests (CAD
#: exports round the moments)
REL_TOL = 1e-9
_MOVABLE = ("revolute", "continuous", "prismatic", "floating", "planar")
_log = logging.getLogger(__name__)


def _packaged(path: Path) -> bool:
    """Whether ``path`` is one of the URDFs example-robot-data ships."""
    from ffplanner.model import robots

    try:
        real = path.resolve()
        return any(real.is_relative_to(Path(d).resolve()) for d in robots.package_dirs())
    except Exception:  # no example-robot-data: nothing is packaged
        return False


#: the warnings already given in this process: a packaged URDF loaded again (a script
#: that plans several tasks of one robot) says the same things once
_WARNED: set[tuple[str, str]] = set()


def _implausible(message: str, path: Path, strict: bool) -> None:
    """A finding that is an error for a user's URDF and a warning (once per process) for a
    packaged one."""
    if strict:
        raise ModelError(message, file=path)
    if (str(path), message) not in _WARNED:
        _WARNED.add((str(path), message))
        _log.warning("%s: %s", path, message)


def _floats(text: str | None, n: int, what: str, path: Path, default: str | None = None) -> list[float]:
    if text is None:
        if default is None:
            raise ModelError(f"{what}: missing", file=path)
        text = default
    parts = text.split()
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ModelError(f"{what}: got {text[:60]!r}, expected {n} number(s)", file=path) from None
    if len(vals) != n:
        raise ModelError(f"{what}: got {text[:60]!r}, expected {n} number(s)", file=path)
    if not all(math.isfinite(v) for v in vals):
        raise ModelError(f"{what}: got {text[:60]!r}, expected finite numbers", file=path)
    return vals


def parse(path: str | Path) -> ET.Element:
    """The URDF's root element (size-capped; the XML parser does not resolve external
    entities).

    Raises:
        ModelError: missing, too large, not XML.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise ModelError(
                f"the URDF is {size} bytes, more than the limit of {MAX_URDF_BYTES} bytes", file=path
            )
        return ET.parse(path).getroot()
    except OSError as exc:
        raise ModelError(f"cannot read the URDF: {exc.strerror or exc}", file=path) from None
    except ET.ParseError as exc:
        raise ModelError(f"malformed URDF (XML error: {exc})", file=path) from None


def _origin(el: ET.Element | None, what: str, path: Path) -> None:
    if el is None:
        return
    _floats(el.get("xyz"), 3, f"{what} <origin xyz>", path, "0 0 0")
    _floats(el.get("rpy"), 3, f"{what} <origin rpy>", path, "0 0 0")


def _link_mass(link: ET.Element, path: Path, strict: bool = True) -> float:
    """The link's mass [kg] after checking its inertial element."""
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    what = f"link '{name}'"
    _origin(inertial.find("origin"), what + " inertial", path)
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise ModelError(f"{what}: <inertial> without <mass>", file=path)
    (mass,) = _floats(mass_el.get("value"), 1, f"{what} <mass value>", path)
    inertia_el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    vals = {
        k: _floats(
            inertia_el.get(k) if inertia_el is not None else None, 1, f"{what} <inertia {k}>", path, "0"
        )[0]
        for k in keys
    }
    inertia = np.array(
        [
            [vals["ixx"], vals["ixy"], vals["ixz"]],
            [vals["ixy"], vals["iyy"], vals["iyz"]],
            [vals["ixz"], vals["iyz"], vals["izz"]],
        ]
    )
    if mass < 0:
        raise ModelError(
            f"{what}: mass {mass:g} kg is negative (expected a mass > 0, or no "
            "<inertial> for a massless link)",
            file=path,
        )
    moments = np.linalg.eigvalsh(inertia)
    scale = max(float(np.abs(moments).max()), 1e-300)
    shown = f"ixx..izz = {', '.join(f'{vals[k]:g}' for k in keys)} kg m^2"
    if moments[0] < -REL_TOL * scale - 1e-15:
        _implausible(
            f"{what}: the inertia matrix ({shown}) has a negative principal moment "
            f"({', '.join(f'{m:.4g}' for m in moments)}): no body has it",
            path,
            strict,
        )
    if mass == 0:
        if np.any(inertia != 0):
            _implausible(
                f"{what}: mass 0 with a non-zero inertia (expected a mass > 0, or "
                "mass 0 and zero inertia for a massless link)",
                path,
                strict,
            )
        return 0.0
    if moments[0] <= REL_TOL * scale:
        _implausible(
            f"{what}: the inertia matrix ({shown}) is not positive definite "
            f"(principal moments {', '.join(f'{m:.4g}' for m in moments)}); a body of "
            "mass > 0 has three positive principal moments (give a point mass a "
            "small inertia)",
            path,
            strict,
        )
    a, b, c = moments
    if a + b < c * (1 - 1e-6):
        _implausible(
            f"{what}: the principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 break "
            "the triangle inequality I1 + I2 >= I3: no mass distribution has this "
            "inertia",
            path,
            strict,
        )
    return mass


def check_urdf(path: str | Path, root: ET.Element | None = None) -> None:
    """Check the physics and structure of the URDF at ``path`` (see the module docstring).

    Raises:
        ModelError: naming the file, the link or joint and the value at fault.
    """
    path = Path(path)
    root = parse(path) if root is None else root
    strict = not _packaged(path)
    links: dict[str, ET.Element] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if name is None:
            continue  # the loader's structural check names it
        if name in links:
            raise ModelError(f"link '{name}' is defined twice", file=path)
        links[name] = link
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                _origin(el.find("origin"), f"link '{name}' <{tag}>", path)
    if not links:
        return  # the loader's structural check names it
    mass = {name: _link_mass(link, path, strict) for name, link in links.items()}
    parent_of: dict[str, tuple[str | None, str]] = {}  # child link -> (joint, parent link)
    children: dict[str, list[tuple[str | None, str, str]]] = {n: [] for n in links}
    for joint in root.findall("joint"):
        jname, jtype = joint.get("name"), joint.get("type")
        parent_el, child_el = joint.find("parent"), joint.find("child")
        parent = parent_el.get("link") if parent_el is not None else None
        child = child_el.get("link") if child_el is not None else None
        if (
            parent is None
            or child is None
            or jtype is None
            or parent not in links
            or child not in links
            or jtype not in ("fixed", *_MOVABLE)
        ):
            continue  # the structural check of the loader names it
        what = f"joint '{jname}'"
        if parent == child:
            raise ModelError(f"{what}: link '{child}' is its own parent (a kinematic loop)", file=path)
        if child in parent_of:
            other = parent_of[child][0]
            raise ModelError(
                f"kinematic loop: link '{child}' is the child of joints '{other}' "
                f"and '{jname}'; a URDF is a tree: cut the loop at one joint and "
                "declare it under 'closures' in the system file",
                file=path,
            )
        parent_of[child] = (jname, parent)
        children[parent].append((jname, jtype, child))
        _origin(joint.find("origin"), what, path)
        if jtype in ("revolute", "continuous", "prismatic", "planar"):
            axis = joint.find("axis")
            xyz = _floats(
                axis.get("xyz") if axis is not None else None, 3, f"{what} <axis xyz>", path, "1 0 0"
            )
            if math.hypot(*xyz) <= 1e-12:
                raise ModelError(
                    f"{what}: the axis is zero (xyz = {' '.join(f'{v:g}' for v in xyz)});"
                    " expected a non-zero direction",
                    file=path,
                )
        limit = joint.find("limit")
        if limit is not None:
            got = {
                k: _floats(limit.get(k), 1, f"{what} <limit {k}>", path, "0")[0]
                for k in ("lower", "upper", "effort", "velocity")
            }
            if "lower" in limit.attrib and "upper" in limit.attrib and got["lower"] > got["upper"]:
                raise ModelError(
                    f"{what}: <limit lower={got['lower']:g} upper={got['upper']:g}> has lower > upper",
                    file=path,
                )
        dyn = joint.find("dynamics")
        if dyn is not None:
            for k in ("damping", "friction"):
                _floats(dyn.get(k), 1, f"{what} <dynamics {k}>", path, "0")
    roots = [n for n in links if n not in parent_of]
    if not roots:
        raise ModelError(
            "kinematic loop: every link is the child of a joint, so the joints "
            "form a cycle; a URDF is a tree: declare loops under 'closures' in "
            "the system file",
            file=path,
        )
    if len(roots) > 1:
        raise ModelError(
            f"the links are not connected: {', '.join(sorted(roots)[:6])} each have "
            "no parent joint (expected one root link)",
            file=path,
        )
    reached = _subtree_masses(roots[0], children, mass)
    unreached = [n for n in links if n not in reached]
    if unreached:
        raise ModelError(
            f"kinematic loop: the links {', '.join(sorted(unreached)[:6])} form a "
            "cycle of joints unreachable from the root link "
            f"'{roots[0]}'; declare loops under 'closures' in the system file",
            file=path,
        )
    for kids in children.values():
        for jname, jtype, child in kids:
            if jtype in _MOVABLE and reached[child] <= 0.0:
                _implausible(
                    f"joint '{jname}' ({jtype}) moves no mass: link '{child}' and "
                    "everything it carries are massless, so its equation of motion is "
                    "singular (expected a body of mass > 0 behind every movable joint)",
                    path,
                    strict,
                )


def _subtree_masses(
    root: str, children: dict[str, list[tuple[str | None, str, str]]], mass: dict[str, float]
) -> dict[str, float]:
    """Mass carried by each link (its own and its descendants') [kg], without recursion."""
    order: list[str] = []
    stack = [root]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(c for _, _, c in children[n])
    total: dict[str, float] = {}
    for n in reversed(order):
        total[n] = mass[n] + sum(total[c] for _, _, c in children[n])
    return total


def check_model(model, path: str | Path | None = None) -> None:
    """Check the Pinocchio model built from a URDF: every inertia finite, and the
    joint-space mass matrix at the neutral configuration finite and positive definite.

    Raises:
        ModelError: naming the joints whose mass-matrix rows are degenerate.
    """
    import pinocchio as pin

    for i, inertia in enumerate(model.inertias):
        vals = np.concatenate(
            [[inertia.mass], np.asarray(inertia.lever).ravel(), np.asarray(inertia.inertia).ravel()]
        )
        if not np.all(np.isfinite(vals)):
            raise ModelError(f"the body of joint '{model.names[i]}' has a non-finite inertia", file=path)
    if model.nv == 0:
        return
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    if not np.all(np.isfinite(M)):
        raise ModelError("the mass matrix at the neutral configuration is not finite", file=path)
    scale = max(float(np.abs(np.diag(M)).max()), 1e-300)
    try:
        np.linalg.cholesky(M + 0.0)
        ok = float(np.linalg.eigvalsh(M).min()) > 1e-12 * scale
    except np.linalg.LinAlgError:
        ok = False
    if not ok:
        weak = []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            block = M[jm.idx_v : jm.idx_v + jm.nv, jm.idx_v : jm.idx_v + jm.nv]
            if block.size and float(np.linalg.eigvalsh(block).min()) <= 1e-12 * scale:
                weak.append(model.names[j])
        _implausible(
            "the joint-space mass matrix at the neutral configuration is singular"
            + (f": joint(s) {', '.join(weak)} move no inertia about their axis" if weak else "")
            + " (expected bodies with mass and inertia behind "
            "every movable joint)",
            Path(path or "model"),
            path is None or not _packaged(Path(path)),
        )
