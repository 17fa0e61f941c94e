"""Reading a ``result.npz`` that may be damaged or hostile, before anything uses it.

A result file comes from anywhere (a colleague's run folder, a download). Before
:meth:`ffplanner.Result.load` hands its arrays to ``replay``, ``plot`` or ``view``, this
module checks, with nothing decompressed yet, that it is a zip of ``.npy`` members whose
declared sizes stay within :data:`MAX_BYTES` and whose headers have plain dtypes (no
objects, so no pickle) and sizes that match; then, on the arrays, that every member
needed is there with the dtype, the shape and the finiteness a plan produces, and that
the JSON metadata has the types its readers expect. Any failure is an
:class:`~ffplanner.errors.FFPlannerError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ffplanner.errors import FFPlannerError
from ffplanner.run.run_info import RunInfo, RunInfoError

#: largest total decompressed size of a result file [bytes] (a plan of 6400 nodes of a
#: 7-DOF arm is a few megabytes)
MAX_BYTES = 256 << 20
#: largest JSON metadata member [characters]
MAX_INFO = 16 << 20
ARRAYS = ("t", "q", "v", "qdd", "a", "lam", "u", "y", "y_des")
REQUIRED = (*ARRAYS, "history", "history_fields", "info")


class ResultArchive:
    """The members of a checked result file: ``files`` and ``archive[name]`` (an array),
    used like numpy's ``NpzFile`` in a ``with`` block."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self._arrays = arrays
        self.files = list(arrays)

    def __getitem__(self, name: str) -> np.ndarray:
        return self._arrays[name]

    def __enter__(self) -> ResultArchive:
        return self

    def __exit__(self, *exc) -> None:
        pass


def _fail(path: Path, what: str) -> FFPlannerError:
    return FFPlannerError(
        f"{path}: not a usable ffplanner result: {what} (expected a "
        "result.npz written by 'ffplanner plan'; the file is damaged or "
        "was not made by ffplanner)"
    )


def open_result(path: str | Path) -> ResultArchive:
    """Read every member of the result file ``path`` after checking the zip directory and
    each ``.npy`` header (dtype, shape, size) against :data:`MAX_BYTES`.

    Raises:
        FFPlannerError: not a zip, too large, a member missing, an object or structured
            dtype, a header whose size disagrees with the member.
    """
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile, ValueError, EOFError) as exc:
        raise _fail(path, f"not a readable zip archive ({exc})") from None
    with zf:
        infos = {i.filename: i for i in zf.infolist()}
        total = sum(i.file_size for i in infos.values())
        if total > MAX_BYTES:
            raise _fail(
                path, f"its members decompress to {total} bytes, more than the limit of {MAX_BYTES} bytes"
            )
        missing = [k for k in REQUIRED if f"{k}.npy" not in infos]
        if missing:
            raise _fail(path, f"member(s) {', '.join(missing)} missing")
        arrays = {}
        for name, info in infos.items():
            if not name.endswith(".npy"):
                continue
            arrays[name[:-4]] = _read_member(zf, info, path)
    return ResultArchive(arrays)


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> np.ndarray:
    fmt = np.lib.format
    key = info.filename[:-4]
    try:
        with zf.open(info) as f:
            version = fmt.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = fmt.read_array_header_2_0(f)
            else:
                raise ValueError(f"npy format version {version}")
            header = f.tell()
            if dtype.hasobject or dtype.fields is not None or dtype.kind not in "fiubU":
                raise ValueError(f"dtype {dtype}")
            count = math.prod(shape)
            if count * dtype.itemsize + header != info.file_size:
                raise ValueError(
                    f"header says {shape} of {dtype}, the member has {info.file_size - header} bytes of data"
                )
        with zf.open(info) as f:
            return fmt.read_array(f, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, RuntimeError) as exc:
        raise _fail(path, f"member '{key}': {exc}") from None


def read_info(path: Path, archive: ResultArchive) -> dict[str, Any]:
    """The JSON metadata member, parsed (bounded size and nesting)."""
    raw = archive["info"]
    if raw.dtype.kind != "U" or raw.shape != () or raw.dtype.itemsize > 4 * MAX_INFO:
        raise _fail(path, "member 'info' is not one JSON text")
    try:
        info = json.loads(str(raw))
    except (ValueError, RecursionError) as exc:
        raise _fail(path, f"member 'info' is not valid JSON ({str(exc)[:80]})") from None
    if not isinstance(info, dict):
        raise _fail(path, "member 'info' is not a JSON object")
    return info


# --------------------------------------------------------------------- checks
def _strings(x: Any) -> bool:
    return isinstance(x, list) and all(isinstance(s, str) for s in x)


def _number(x: Any, none_ok: bool = True) -> bool:
    return (x is None and none_ok) or (isinstance(x, (int, float)) and not isinstance(x, bool))


def check_result(path: str | Path, archive: ResultArchive, info: dict[str, Any]) -> RunInfo:
    """Check the arrays and metadata of a result file against each other; the run's
    record, typed.

    Raises:
        FFPlannerError: naming the member or field at fault and what was expected.
    """
    from ffplanner.solvers.sqp import Iteration, Status

    path = Path(path)
    arr = {k: archive[k] for k in ARRAYS}
    for k, a in arr.items():
        if a.dtype.kind != "f":
            raise _fail(path, f"array '{k}' has dtype {a.dtype}, expected floating point")
    t = arr["t"]
    if t.ndim != 1 or len(t) < 2:
        raise _fail(path, f"array 't' has shape {t.shape}, expected (N,) with N >= 2")
    n = len(t)
    for k in ARRAYS[1:]:
        if arr[k].ndim != 2 or arr[k].shape[0] != n:
            raise _fail(path, f"array '{k}' has shape {arr[k].shape}, expected ({n}, ...) like 't'")
    for k, a in arr.items():
        bad = ~np.isfinite(a)
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise _fail(
                path,
                f"array '{k}' holds {int(bad.sum())} non-finite value(s) "
                f"(NaN or inf), the first at node {row}",
            )
    if np.any(np.diff(t) <= 0):
        raise _fail(path, "the times 't' do not increase strictly")
    nq, nv = arr["q"].shape[1], arr["v"].shape[1]
    if nq < 1 or nv < 1 or nv > nq:
        raise _fail(path, f"q has {nq} and v {nv} columns, expected 1 <= nv <= nq")
    for k in ("qdd", "a"):
        if arr[k].shape[1] != nv:
            raise _fail(path, f"array '{k}' has {arr[k].shape[1]} columns, expected nv = {nv}")
    if arr["y_des"].shape != arr["y"].shape:
        raise _fail(path, f"'y_des' has shape {arr['y_des'].shape}, expected {arr['y'].shape}")

    for key in ("joint_names", "coordinate_names", "actuator_names", "output_names", "passive_names"):
        if not _strings(info.get(key)):
            raise _fail(path, f"info '{key}' is not a list of names")
    if len(info["actuator_names"]) != arr["u"].shape[1]:
        raise _fail(
            path, f"{len(info['actuator_names'])} actuator names for {arr['u'].shape[1]} control columns"
        )
    if len(info["output_names"]) != arr["y"].shape[1]:
        raise _fail(path, f"{len(info['output_names'])} output names for {arr['y'].shape[1]} output columns")
    if len(info["coordinate_names"]) > nq:
        raise _fail(path, f"{len(info['coordinate_names'])} coordinate names for {nq} coordinates")
    pidx = info.get("passive_index")
    if (
        not isinstance(pidx, list)
        or len(pidx) != len(info["passive_names"])
        or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < nv for i in pidx)
    ):
        raise _fail(path, f"info 'passive_index' is not one index in [0, {nv}) per passive name")
    if info.get("status") not in {s.value for s in Status}:
        raise _fail(
            path,
            f"unknown status {str(info.get('status'))[:40]!r}; expected one "
            f"of {', '.join(s.value for s in Status)}",
        )
    it = info.get("iterations")
    if not isinstance(it, int) or isinstance(it, bool) or it < 0:
        raise _fail(path, "info 'iterations' is not an integer >= 0")
    if not _number(info.get("objective")):
        raise _fail(path, "info 'objective' is not a number")
    for key in ("timings", "residuals"):
        d = info.get(key)
        if not isinstance(d, dict) or not all(_number(v) for v in d.values()):
            raise _fail(path, f"info '{key}' is not a mapping of numbers")
    try:
        run_info = RunInfo.from_dict(info.get("meta"), nodes=n, nq=nq)
    except RunInfoError as exc:
        raise _fail(path, f"info {exc}") from None

    fields = archive["history_fields"]
    hist = archive["history"]
    names = list(Iteration.__dataclass_fields__)
    if fields.dtype.kind != "U" or fields.ndim != 1 or [str(f) for f in fields] != names:
        raise _fail(path, f"'history_fields' is not {names}")
    if hist.dtype.kind != "f" or hist.ndim != 2 or hist.shape[1] != len(names):
        raise _fail(path, f"'history' has shape {hist.shape}, expected (iterations, {len(names)})")
    ints = [names.index("iteration"), names.index("qp_iterations")]
    if not np.all(np.isfinite(hist[:, ints])):
        raise _fail(path, "'history' has non-finite iteration counts")
    return run_info
