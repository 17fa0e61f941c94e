"""Output folders that never destroy a user's files.

Every folder ffplanner writes (a run folder, a failed run's diagnostics, a sweep folder)
carries a marker file, :data:`MARKER`. An output path given by the user (``--out``) must
be new or an existing ffplanner folder of the same kind; anything else — a folder of
the user's, a regular file, a symbolic link — is refused before any work starts and
checked again, under a lock, just before the new folder is renamed into place.

The folder is built under a unique temporary name that carries the writer's process id
(``.NAME.ffplanner-tmp.PID.TOKEN``), so the temporary folders and displaced old folders
(``.NAME.ffplanner-old.PID.TOKEN``) of a killed writer are recognizable: the next writer
into the same parent folder removes them (and puts back an old folder whose replacement
never arrived). The swap itself runs with SIGINT and SIGTERM blocked and under an
``flock`` on the parent folder, so concurrent writers to one path each leave a complete
folder (the last one wins) and a signal cannot leave the path missing.

See docs/security.md for the threat model.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import re
import secrets
import shutil
import signal
import stat
from collections.abc import Iterator
from pathlib import Path

from ffplanner.errors import OutputError

#: the file every ffplanner output folder carries; its JSON says which kind of folder
MARKER = ".ffplanner-run"
#: kinds of output folder; ``plan`` replaces only "run" folders, ``sweep`` only "sweep";
#: ``plot --out`` marks the new folders it creates "plots" (so it may redo its PNGs)
KINDS = ("run", "sweep", "plots")
TMP_TAG = "ffplanner-tmp"
OLD_TAG = "ffplanner-old"
_STALE = re.compile(
    r"^\.(?P<name>.+)\.(?P<tag>ffplanner-tmp|ffplanner-old)\."
    r"(?P<pid>\d+)\.(?P<token>[0-9a-f]{8,})(?P<suffix>(\.[^.]*)?)$"
)
_MARKER_MAX = 4096  # bytes: a marker is a line of JSON


# ------------------------------------------------------------------- markers
def read_marker(folder: Path) -> str | None:
    """The kind recorded in ``folder``'s marker, or ``None`` if it has no valid marker.

    The marker must be a small regular file (not a link) holding ``{"ffplanner": KIND}``.
    """
    path = Path(folder) / MARKER
    try:
        st = os.lstat(path)
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MARKER_MAX:
            return None
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    kind = doc.get("ffplanner") if isinstance(doc, dict) else None
    return kind if kind in KINDS else None


def write_marker(folder: Path, kind: str) -> None:
    """Mark ``folder`` as an ffplanner folder of ``kind`` (one of :data:`KINDS`)."""
    from ffplanner import __version__

    if kind not in KINDS:
        raise ValueError(f"unknown output folder kind {kind!r}")
    (Path(folder) / MARKER).write_text(
        json.dumps({"ffplanner": kind, "version": __version__}) + "\n", encoding="utf-8"
    )


def is_ffplanner_folder(folder: Path) -> bool:
    """True for a folder carrying the marker, and for a run folder written before the
    marker existed (``result.npz`` and ``summary.json`` present)."""
    folder = Path(folder)
    if read_marker(folder) is not None:
        return True
    return (folder / "result.npz").is_file() and (folder / "summary.json").is_file()


# ------------------------------------------------------------------- targets
def io_error(exc: OSError, path: Path | str, action: str = "write", inner: str | None = None) -> OutputError:
    """An :class:`OutputError` for ``exc`` that names ``path`` (and ``inner``, the file
    being written inside it) and the errno."""
    code = errno.errorcode.get(exc.errno or 0, "")
    why = exc.strerror or str(exc)
    hint = {
        errno.ENOSPC: "free some space or write elsewhere",
        errno.EROFS: "the file system is read-only; write elsewhere",
        errno.EACCES: "no permission; write elsewhere or fix the permissions",
        errno.EPERM: "not permitted; write elsewhere or fix the permissions",
        errno.ENOTDIR: "a part of the path is a regular file, not a folder",
        errno.EDQUOT: "disk quota exceeded",
    }.get(exc.errno or -1)
    if inner is None and exc.filename and str(exc.filename) != str(path):
        inner = Path(str(exc.filename)).name
    where = f" (while writing {inner})" if inner else ""
    text = f"cannot {action} {path}: {why}{f' [{code}]' if code else ''}{where}"
    return OutputError(text + (f"; {hint}" if hint else ""), path=path, errno=exc.errno)


def check_target(path: str | Path, kind: str = "run", flag: str = "--out") -> Path:
    """Validate an output folder path before anything is written; returns it.

    Accepted: a path that does not exist (its parents are created later), or an existing
    ffplanner folder of ``kind`` (carrying :data:`MARKER`).

    Raises:
        OutputError: anything else — an existing folder without the marker, a regular
            file, a symbolic link, a path under a regular file, a name like ``.``.
    """
    p = Path(path)
    if p.name in ("", ".", ".."):
        raise OutputError(
            f"{flag} {str(path)!r}: expected the path of a new folder or of an "
            "ffplanner run folder, not '.' or '..' or a root",
            path=p,
        )
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        _check_parents(p, flag)
        return p
    except NotADirectoryError:
        _check_parents(p, flag)
        raise OutputError(f"{flag} {p}: a part of the path is not a folder", path=p) from None
    except OSError as exc:
        raise io_error(exc, p, "inspect") from None
    nothing = "; nothing was changed"
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(
            f"{flag} {p} is a symbolic link; expected a new path or an ffplanner "
            f"{kind} folder (links are not followed){nothing}",
            path=p,
        )
    if not stat.S_ISDIR(st.st_mode):
        raise OutputError(
            f"{flag} {p} is an existing file, not a folder; ffplanner never "
            f"replaces a file it did not create: choose a new path{nothing}",
            path=p,
        )
    found = read_marker(p)
    if found is None:
        raise OutputError(
            f"{flag} {p} is an existing folder that is not an ffplanner {kind} folder (it has "
            f"no {MARKER} marker); ffplanner replaces only folders it wrote: choose a new path "
            f"or remove the folder yourself{nothing}",
            path=p,
        )
    if found != kind:
        raise OutputError(
            f"{flag} {p} is an ffplanner {found} folder, not a {kind} folder; choose another path{nothing}",
            path=p,
        )
    return p


def _check_parents(p: Path, flag: str) -> None:
    """The nearest existing ancestor of ``p`` must be a folder (not a file)."""
    for parent in p.parents:
        try:
            st = os.stat(parent)
        except FileNotFoundError:
            continue
        except NotADirectoryError:
            continue
        except OSError as exc:
            raise io_error(exc, parent, "inspect") from None
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(
                f"{flag} {p}: {parent} is a regular file, not a folder [ENOTDIR]", path=p, errno=errno.ENOTDIR
            )
        return


# --------------------------------------------------------------- primitives
def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def temp_name(name: str, tag: str = TMP_TAG, suffix: str = "") -> str:
    """A unique hidden name beside ``name`` that records this process id."""
    return f".{name}.{tag}.{os.getpid()}.{secrets.token_hex(6)}{suffix}"


def clean_stale(parent: Path) -> list[Path]:
    """Remove the temporary files and folders of dead ffplanner writers in ``parent``.

    An entry qualifies only if its name has the temporary pattern, the process id in it
    is not running, and (for a folder) it carries the marker or is empty. A displaced old
    folder whose target is missing (the writer died between the two renames) is put back
    instead. Returns the paths removed or restored.
    """
    done: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return done
    for e in entries:
        m = _STALE.match(e.name)
        if not m or _alive(int(m["pid"])):
            continue
        path = Path(e.path)
        try:
            if e.is_dir(follow_symlinks=False):
                if read_marker(path) is None and any(path.iterdir()):
                    continue  # not recognizably ours
                target = path.parent / m["name"]
                if m["tag"] == OLD_TAG and not os.path.lexists(target):
                    os.rename(path, target)
                else:
                    shutil.rmtree(path)
            elif e.is_file(follow_symlinks=False) and m["tag"] == TMP_TAG:
                path.unlink()
            else:
                continue
        except OSError:
            continue
        done.append(path)
    return done


_libc: ctypes.CDLL | bool | None = None  # None: not looked up; False: unavailable


def rename_noreplace(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst`` only if ``dst`` does not exist (``renameat2`` with
    ``RENAME_NOREPLACE``; where the kernel or file system lacks it, a check then rename)."""
    global _libc
    if _libc is None:
        try:
            _libc = ctypes.CDLL(None, use_errno=True)
        except OSError:
            _libc = False
    fn = getattr(_libc, "renameat2", None) if _libc else None
    if fn is not None:
        at_fdcwd, noreplace = -100, 1
        if fn(at_fdcwd, os.fsencode(src), at_fdcwd, os.fsencode(dst), noreplace) == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.EINVAL, errno.ENOSYS):
            raise OSError(err, os.strerror(err), str(dst))
    if os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(dst))
    os.rename(src, dst)


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """An exclusive ``flock`` on ``folder`` (released on exit; leaves no file behind)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError as exc:
        raise io_error(exc, folder, "lock") from None
    try:
        with contextlib.suppress(OSError):  # a file system without locks: no lock
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held back (delivered on exit) around a step that must not be cut."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ------------------------------------------------------------------ writers
@contextlib.contextmanager
def output_folder(
    out_dir: str | Path, kind: str = "run", overwrite: bool = True, flag: str = "output folder"
) -> Iterator[Path]:
    """Build an ffplanner folder under a temporary name and rename it to ``out_dir`` when
    the ``with`` block succeeds: ``out_dir`` ends complete, or (if the block fails) as it
    was. Yields the temporary folder, which already carries the marker.

    Raises:
        OutputError: ``out_dir`` is not a new path or an ffplanner folder of ``kind`` (or
            exists and ``overwrite`` is false), or an I/O error, naming the path.
    """
    out = check_target(out_dir, kind, flag)
    if not overwrite and os.path.lexists(out):
        raise OutputError(f"{out} exists", path=out)
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(exc, parent, "create") from None
    clean_stale(parent)
    tmp = parent / temp_name(out.name)
    try:
        os.mkdir(tmp, 0o755)
    except OSError as exc:
        raise io_error(exc, out) from None
    try:
        try:
            write_marker(tmp, kind)
            yield tmp
            old = _swap_in(tmp, out, kind, overwrite, flag)
        except OSError as exc:
            raise io_error(exc, out) from None
        except OutputError as exc:  # a file written inside: name the folder the user gave
            if exc.errno is None or not str(exc.path).startswith(str(tmp)):
                raise
            inner = Path(str(exc.path)).relative_to(tmp)
            raise io_error(OSError(exc.errno, os.strerror(exc.errno)), out, inner=str(inner)) from None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _swap_in(tmp: Path, out: Path, kind: str, overwrite: bool, flag: str) -> Path | None:
    """Rename ``tmp`` to ``out`` (moving an old ffplanner folder aside first); returns the
    old folder's temporary path, to be removed."""
    with locked(out.parent), signals_blocked():
        check_target(out, kind, flag)  # it may have changed while the folder was built
        if not os.path.lexists(out):
            rename_noreplace(tmp, out)
            return None
        if not overwrite:
            raise OutputError(f"{out} exists", path=out)
        old = out.parent / temp_name(out.name, OLD_TAG)
        os.rename(out, old)
        try:
            rename_noreplace(tmp, out)
        except BaseException:
            os.rename(old, out)
            raise
        return old


@contextlib.contextmanager
def output_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); when the ``with`` block
    succeeds it is renamed to ``path`` (mode 0644), otherwise removed.

    An existing ``path`` is replaced only inside an ffplanner folder
    (:func:`is_ffplanner_folder`): ffplanner never replaces a file it did not create.

    Raises:
        OutputError: ``path`` exists outside an ffplanner folder, is not a regular file,
            or an I/O error, naming the path.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(exc, path.parent, "create") from None
    check_replaceable(path)
    tmp = path.parent / temp_name(path.stem, suffix=path.suffix)
    try:
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            os.close(fd)
            yield tmp
            os.chmod(tmp, 0o644)
            with signals_blocked():
                check_replaceable(path)
                os.replace(tmp, path)
        except OSError as exc:
            raise io_error(exc, path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def check_replaceable(path: Path, flag: str | None = None) -> None:
    """Refuse an existing ``path`` that ffplanner may not replace (see :func:`output_file`)."""
    name = f"{flag} {path}" if flag else str(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise io_error(exc, path, "inspect") from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{name} exists and is not a regular file; choose a new path; nothing was changed", path=path
        )
    if not (is_ffplanner_folder(path.parent) or _made_by_ffplanner(path)):
        raise OutputError(
            f"{name} exists outside an ffplanner folder; ffplanner never replaces "
            "a file it did not create: choose a new path or remove it yourself; "
            "nothing was changed",
            path=path,
        )


#: the tag a playback page carries in its head, so a later write may replace it
PAGE_TAG = '<meta name="generator" content="ffplanner playback">'


def _made_by_ffplanner(path: Path) -> bool:
    """A page ffplanner wrote (its head carries :data:`PAGE_TAG`)."""
    if path.suffix.lower() != ".html":
        return False
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return PAGE_TAG.encode() in head


def run_targets(out: str | Path, flag: str = "--out") -> tuple[Path, Path]:
    """Check a plan's run folder ``out`` and its diagnostics folder ``<out>.failed`` (both
    must be new or ffplanner run folders); returns both paths.

    Raises:
        OutputError: see :func:`check_target`.
    """
    out = check_target(out, "run", flag)
    diag = out.with_name(out.name + ".failed")
    check_target(diag, "run", "diagnostics folder (kept when a solve fails)")
    return out, diag
