"""Any link of any URDF made flexible: the ``flexible:`` section of a system file.

``flexible: {<link>: {segments: n, EI: ..., damping_ratio: ...}}`` replaces the rigid link
between its parent joint and its (single movable, else single) child joint by the lumped
beam of :mod:`ffplanner.model.flexible` (rigid finite elements, springs ``EI/ℓ`` at the
segments' middles with the clamp correction; docs/flexible.md):

- the beam runs from the link's origin (its parent joint) to the child joint's origin; its
  length and axis come from the URDF;
- the link's mass is distributed along the beam with a linear density that keeps the mass
  and the centre of mass along the axis (clipped to a density ≥ 0); the rest of its
  inertia (the part that is not the line distribution's) is shared in proportion to mass,
  so the total inertia about the centre of mass is kept (up to that clipping);
- the element joints bend about the plane's normal on planar machines (``plane:``), about
  two axes across the beam otherwise; they are passive with ``c = EI/ℓ`` and Rayleigh
  damping ``d = β c``, ``β = 2ζ/ω₁`` with ω₁ the first frequency of the link as a uniform
  cantilever clamped at its parent joint (``1.8751² √(EI/(m L³))``, an estimate);
- the child joint is re-attached to the last segment; the rest of the robot is unchanged.
  The link's own visuals are replaced by one cylinder per segment, so the playback shows
  the bending.

The transformed URDF is written once per content into the user's cache folder
(``$XDG_CACHE_HOME/ffplanner/flexible``, else ``~/.cache/ffplanner/flexible``) with
absolute mesh paths, so that runs and the playback can load it again.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ffplanner.config import Section
from ffplanner.errors import ConfigError
from ffplanner.model.flexible import END_SHIFT, N_MAX, N_MIN

#: the first cantilever eigenvalue β₁L of the Euler–Bernoulli beam
BETA1_L = 1.8751040687
_AXES_N = {"xy": (0.0, 0.0, 1.0), "xz": (0.0, 1.0, 0.0), "yz": (1.0, 0.0, 0.0)}


@dataclass(frozen=True)
class FlexSpec:
    """One flexible link: ``segments`` n, bending stiffness ``EI`` [N m²], modal damping
    ratio ``damping_ratio`` [-] of its first cantilever mode."""

    link: str
    segments: int
    EI: float
    damping_ratio: float = 0.01


@dataclass(frozen=True)
class FlexJoint:
    """A generated elastic joint: ``stiffness`` [N m/rad], ``damping`` [N m s/rad]."""

    name: str
    stiffness: float
    damping: float


def parse_specs(sec: Section) -> list[FlexSpec]:
    """The ``flexible:`` section of a system file."""
    out = []
    for link in sec.keys():
        s = sec.section(link)
        s.check_keys(["segments", "EI", "damping_ratio"])
        out.append(
            FlexSpec(
                link,
                int(s.number("segments", low=N_MIN, high=N_MAX, integer=True)),
                s.number("EI", low=0.0, low_open=True),
                s.number("damping_ratio", 0.01, low=0.0, high=0.99),
            )
        )
    return out


def _xyz(el, key: str) -> np.ndarray:
    text = el.get(key) if el is not None else None
    return np.zeros(3) if not text else np.array([float(x) for x in text.split()])


def _origin(el) -> pin.SE3:
    o = el.find("origin") if el is not None else None
    return pin.SE3(pin.rpy.rpyToMatrix(*_xyz(o, "rpy")), _xyz(o, "xyz"))


def _required(el: ET.Element, tag: str, file: str | os.PathLike[str] | None, field: str) -> ET.Element:
    """The child ``<tag>`` of ``el``; a URDF without it gets a clear error, not an
    AttributeError deep inside the beam's generation."""
    found = el.find(tag)
    if found is None:
        raise ConfigError(
            f"<{el.tag} name='{el.get('name')}'> has no <{tag}>",
            file=file,
            field=field,
            expected=f"a <{el.tag}> with a <{tag}> element",
        )
    return found


def _fmt(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.atleast_1d(v))


def _inertial_el(mass: float, com: np.ndarray, inertia: np.ndarray) -> ET.Element:
    el = ET.Element("inertial")
    ET.SubElement(el, "origin", xyz=_fmt(com), rpy="0 0 0")
    ET.SubElement(el, "mass", value=f"{mass:.12g}")
    i = inertia
    ET.SubElement(
        el,
        "inertia",
        ixx=f"{i[0, 0]:.12g}",
        ixy=f"{i[0, 1]:.12g}",
        ixz=f"{i[0, 2]:.12g}",
        iyy=f"{i[1, 1]:.12g}",
        iyz=f"{i[1, 2]:.12g}",
        izz=f"{i[2, 2]:.12g}",
    )
    return el


def _cylinder(a: np.ndarray, start: float, length: float, radius: float) -> ET.Element:
    vis = ET.Element("visual")
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, a)
    ang = math.atan2(np.linalg.norm(axis), float(z @ a))
    R = (
        pin.exp3(axis / np.linalg.norm(axis) * ang)
        if np.linalg.norm(axis) > 1e-12
        else (np.eye(3) if ang < 1 else np.diag([1.0, -1.0, -1.0]))
    )
    ET.SubElement(vis, "origin", xyz=_fmt(a * (start + length / 2)), rpy=_fmt(pin.rpy.matrixToRpy(R)))
    g = ET.SubElement(vis, "geometry")
    ET.SubElement(g, "cylinder", radius=f"{radius:.6g}", length=f"{length:.12g}")
    return vis


def _bending_axes(a: np.ndarray, normal: np.ndarray | None) -> list[np.ndarray]:
    if normal is not None:
        n = normal - (normal @ a) * a
        if np.linalg.norm(n) < 1e-9:
            raise ValueError("the beam's axis is normal to the machine's plane")
        return [n / np.linalg.norm(n)]
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    b1 = np.cross(a, e)
    b1 /= np.linalg.norm(b1)
    return [b1, np.cross(a, b1)]


def transform(root: ET.Element, spec: FlexSpec, normal: np.ndarray | None, file=None) -> list[FlexJoint]:
    """Replace ``spec.link`` in the URDF tree ``root`` (in place) by the lumped beam.

    Args:
        normal: the plane's normal in the link's frame (planar bending) or ``None``.
    Returns:
        the generated elastic joints.
    """
    field = f"flexible.{spec.link}"
    links = {el.get("name"): el for el in root.findall("link")}
    if spec.link not in links:
        raise ConfigError(
            f"no link '{spec.link}' in the URDF",
            file=file,
            field=field,
            expected="one of " + ", ".join(sorted(n for n in links if n)),
        )
    link = links[spec.link]
    children = [
        j for j in root.findall("joint") if _required(j, "parent", file, field).get("link") == spec.link
    ]
    movable = [j for j in children if j.get("type") != "fixed"]
    ends = movable if movable else children
    if len(ends) != 1:
        raise ConfigError(
            f"link '{spec.link}' has {len(ends)} candidate child joints",
            file=file,
            field=field,
            expected="a link with exactly one movable (or one) child joint, whose origin is the beam's end",
        )
    child = ends[0]
    d = _origin(child).translation
    L = float(np.linalg.norm(d))
    if L < 1e-6:
        raise ConfigError(
            f"the child joint '{child.get('name')}' sits at the link's origin",
            file=file,
            field=field,
            expected="a link of length > 0",
        )
    a = d / L
    inert = link.find("inertial")
    mass = inert.find("mass") if inert is not None else None
    mass_value = mass.get("value") if mass is not None else None
    if inert is None or mass_value is None:
        raise ConfigError(
            f"link '{spec.link}' has no inertial", file=file, field=field, expected="a link with mass"
        )
    m = float(mass_value)
    o = _origin(inert)
    ie = _required(inert, "inertia", file, field)
    Ic = np.array(
        [
            [float(ie.get(k, 0.0)) for k in row]
            for row in (("ixx", "ixy", "ixz"), ("ixy", "iyy", "iyz"), ("ixz", "iyz", "izz"))
        ]
    )
    Ic = o.rotation @ Ic @ o.rotation.T
    com = o.translation
    try:
        axes = _bending_axes(a, normal)
    except ValueError as exc:
        raise ConfigError(str(exc), file=file, field=field) from None
    # linear density rho(x) = m/L (1 + g (x/L - 1/2)) keeps the mass and the axial centre
    g = float(np.clip(12.0 * (com @ a - L / 2) / L, -2.0, 2.0))
    perp = com - (com @ a) * a

    def moments(x0: float, x1: float) -> tuple[float, float, float]:
        """∫ρ, ∫xρ, ∫x²ρ over [x0, x1]."""
        c0, c1 = m / L * (1 - g / 2), m / L * g / L
        return (
            c0 * (x1 - x0) + c1 * (x1**2 - x0**2) / 2,
            c0 * (x1**2 - x0**2) / 2 + c1 * (x1**3 - x0**3) / 3,
            c0 * (x1**3 - x0**3) / 3 + c1 * (x1**4 - x0**4) / 4,
        )

    m0, m1, m2 = moments(0.0, L)
    xbar = m1 / m0
    J = m2 - m0 * xbar**2
    transverse = np.eye(3) - np.outer(a, a)
    rest = Ic - J * transverse
    w, V = np.linalg.eigh(rest)
    rest = V @ np.diag(np.maximum(w, 1e-9 * max(1.0, float(np.trace(Ic))))) @ V.T

    ell = L / spec.segments
    s = (np.arange(spec.segments) + 0.5) * ell
    s[0] -= END_SHIFT * ell
    bounds = np.append(np.insert(s, 0, 0.0), L)
    radius = max(0.01, 0.04 * L)

    def piece(i: int, x_origin: float) -> ET.Element:
        x0, x1 = bounds[i], bounds[i + 1]
        mi, mx, mxx = moments(x0, x1)
        xc = mx / mi
        Ji = mxx - mi * xc**2
        inertia = Ji * transverse + rest * (mi / m)
        return _inertial_el(mi, perp + a * (xc - x_origin), inertia)

    # the clamp stub stays the link itself
    for el in list(link):
        if el.tag in ("inertial", "visual", "collision"):
            link.remove(el)
    link.append(piece(0, 0.0))
    link.append(_cylinder(a, 0.0, bounds[1], radius))
    ratio = spec.damping_ratio
    omega1 = BETA1_L**2 * math.sqrt(spec.EI / (m * L**3))
    c = spec.EI / ell
    out: list[FlexJoint] = []
    parent, prev = spec.link, 0.0
    for i in range(spec.segments):
        seg = f"{spec.link}_seg{i + 1}"
        for k, ax in enumerate(axes):
            jname = f"{spec.link}_flex{i + 1}" + ("" if len(axes) == 1 else "ab"[k])
            child_link = seg if k == len(axes) - 1 else f"{seg}_{'ab'[k]}"
            if child_link != seg:
                ET.SubElement(root, "link", name=child_link)
            j = ET.SubElement(root, "joint", name=jname, type="revolute")
            ET.SubElement(j, "parent", link=parent)
            ET.SubElement(j, "child", link=child_link)
            ET.SubElement(j, "origin", xyz=_fmt(a * (s[i] - prev) if k == 0 else np.zeros(3)), rpy="0 0 0")
            ET.SubElement(j, "axis", xyz=_fmt(ax))
            ET.SubElement(j, "limit", lower="-3.1416", upper="3.1416", effort="0", velocity="100")
            out.append(FlexJoint(jname, c, 2.0 * ratio / omega1 * c))
            parent = child_link
        seg_el = ET.SubElement(root, "link", name=seg)
        seg_el.append(piece(i + 1, s[i]))
        seg_el.append(_cylinder(a, 0.0, bounds[i + 2] - s[i], radius))
        prev = s[i]
    # the child joint hangs from the last segment, at the same place
    _required(child, "parent", file, field).set("link", parent)
    co = child.find("origin")
    if co is None:
        co = ET.SubElement(child, "origin", rpy="0 0 0")
    co.set("xyz", _fmt(d - a * s[-1]))
    return out


def _absolute_meshes(root: ET.Element, base: Path) -> None:
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        if fn and "://" not in fn and not os.path.isabs(fn):
            mesh.set("filename", str((base / fn).resolve()))


def cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ffplanner" / "flexible"


def apply(sec: Section, urdf: Path, plane: str | None, base_model: pin.Model) -> tuple[Path, list[FlexJoint]]:
    """Transform ``urdf`` by the ``flexible:`` section ``sec``; returns the path of the
    transformed URDF (in :func:`cache_dir`) and the generated elastic joints.

    Args:
        base_model: the rigid model (for the plane's normal in each link's frame).
    Raises:
        ConfigError: an unknown link, a link without mass or length, bad parameters.
    """
    specs = parse_specs(sec)
    text = Path(urdf).read_text()
    root = ET.fromstring(text)
    _absolute_meshes(root, Path(urdf).parent)
    data = base_model.createData()
    pin.framesForwardKinematics(base_model, data, pin.neutral(base_model))
    joints: list[FlexJoint] = []
    for spec in specs:
        normal = None
        if plane is not None:
            if not base_model.existFrame(spec.link):
                raise ConfigError(
                    f"no link '{spec.link}' in the model", file=sec.file, field=f"flexible.{spec.link}"
                )
            R = data.oMf[base_model.getFrameId(spec.link)].rotation
            normal = R.T @ np.array(_AXES_N[plane]) if plane in _AXES_N else None
        joints += transform(root, copy.deepcopy(spec), normal, file=sec.file)
    out = ET.tostring(root, encoding="unicode")
    key = hashlib.sha256((str(Path(urdf).resolve()) + "\n" + out).encode()).hexdigest()[:20]
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{Path(urdf).stem}-flexible-{key}.urdf"
    if not path.is_file():
        tmp = folder / f".{path.name}.{os.getpid()}.tmp"
        tmp.write_text('<?xml version="1.0"?>\n' + out)
        tmp.replace(path)
    return path, joints
