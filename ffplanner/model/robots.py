"""Robots by name from the ``example-robot-data`` package.

example-robot-data 6.0.0 ships no Python module: its URDFs live under
``cmeel.prefix/share/example-robot-data/robots/`` in site-packages, found here with
``importlib.metadata.distribution("example-robot-data")``. Their meshes are named
``package://example-robot-data/robots/...``, so the *package directory* to pass to
Pinocchio (``buildGeomFromUrdf(..., package_dirs=[share])``) or to a viewer is the
``cmeel.prefix/share`` folder: :func:`package_dirs`.

Names: every URDF's file stem (``ur5_robot`` also as ``ur5``, ``panda``,
``double_pendulum``, ``double_pendulum_continuous``, ...); a stem used by several
packages is qualified as ``<package>/<stem>`` (``anymal_b_simple/anymal``).
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

from ffplanner.errors import ModelError, UnknownNameError

_DIST = "example-robot-data"
_ROBOTS = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


@functools.lru_cache(maxsize=1)
def share_dir() -> Path:
    """The ``cmeel.prefix/share`` folder of example-robot-data (a package directory).

    Raises:
        ModelError: example-robot-data is not installed.
    """
    try:
        dist = metadata.distribution(_DIST)
    except metadata.PackageNotFoundError:
        raise ModelError(
            "robots by name need the 'example-robot-data' package (pip install example-robot-data)"
        ) from None
    root = Path(str(dist.locate_file(_ROBOTS)))
    if not root.is_dir():
        raise ModelError(f"example-robot-data is installed but {root} does not exist")
    return root.parent.parent


def robots_dir() -> Path:
    """``.../cmeel.prefix/share/example-robot-data/robots``."""
    return share_dir() / "example-robot-data" / "robots"


def package_dirs() -> list[str]:
    """Package directories that resolve example-robot-data's ``package://`` meshes."""
    return [str(share_dir())]


@functools.lru_cache(maxsize=1)
def available() -> dict[str, Path]:
    """Robot name → URDF path, for every URDF in example-robot-data."""
    root = robots_dir()
    files = sorted(root.glob("*/**/*.urdf"))
    by_stem: dict[str, list[Path]] = {}
    for f in files:
        by_stem.setdefault(f.stem, []).append(f)
    names: dict[str, Path] = {}
    for stem, paths in by_stem.items():
        if len(paths) == 1:
            names[stem] = paths[0]
        else:
            for p in paths:
                pkg = p.relative_to(root).parts[0].removesuffix("_description")
                names[f"{pkg}/{stem}"] = p
    for stem in list(names):
        short = stem.removesuffix("_robot")
        if short != stem and short not in names:
            names[short] = names[stem]
    return dict(sorted(names.items()))


def urdf_path(name: str, *, file=None, field: str | None = None) -> Path:
    """The URDF of robot ``name``.

    Raises:
        UnknownNameError: listing the available robot names.
    """
    robots = available()
    if name not in robots:
        raise UnknownNameError("robot", name, robots, file=file, field=field)
    return robots[name]
