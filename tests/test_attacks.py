"""Attacks, run as an attacker or a careless user would, through the command line.

Each attack runs ``ffplanner`` (``ffplanner.cli.main`` in this process, or a subprocess
where a signal, a mount or the peak memory of the process is part of the attack) in a
``tmp_path`` and asserts: the exit code (2, or a clean refusal), no traceback and no
"internal error" on stderr, a bound on the time (and, in subprocesses, on the peak
memory), and that every file that existed before is unchanged (checksums before and
after). Hypothesis mutates the file formats (result files, URDF numbers, YAML numbers);
the rest is a corpus. The threat model is docs/security.md.
"""

from __future__ import annotations

import asyncio
import base64
import errno
import hashlib
import inspect
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
import zipfile
from pathlib import Path

import numpy as np
import pytest
from factories import SERIAL_DIR
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ffplanner
from ffplanner import FFPlannerError
from ffplanner.cli import main

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

#: the planner's grid refinement (where present) is switched off: the attacks need a plan,
#: not an accurate one, and must stay fast
TOL0 = ["--tol", "0"] if "tol" in inspect.signature(ffplanner.Task.override).parameters else []
PAYLOAD = "</div><img src=x onerror=\"document.title='PWNED1'\"><script>document.title='PWNED2'</script>"


# ----------------------------------------------------------------------------- helpers
def snapshot(root: Path) -> dict[str, str]:
    """``{relative path: sha256}`` of every file and ``{path/: 'dir'}`` of every folder."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = (
            "dir"
            if p.is_dir() and not p.is_symlink()
            else ("link:" + os.readlink(p) if p.is_symlink() else hashlib.sha256(p.read_bytes()).hexdigest())
        )
    return out


def cli(capsys, *argv: str, limit: float = 20.0) -> tuple[int, str]:
    """Run the CLI in this process; returns ``(exit code, stderr)`` after the common checks
    (no traceback, no internal error, within ``limit`` seconds)."""
    t0 = time.monotonic()
    code = main([str(a) for a in argv])
    dt = time.monotonic() - t0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    assert dt < limit, (argv, dt)
    return code, err


def sub(argv: list[str], timeout: float = 60.0, **kw) -> tuple[int, str, float, int]:
    """Run ``python -m ffplanner ARGV`` in a subprocess: ``(exit code, stderr, seconds,
    peak resident memory [bytes])`` (the child's own peak, from ``wait4``)."""
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "ffplanner", *map(str, argv)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )
    timer = threading.Timer(timeout, proc.kill)
    timer.start()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    timer.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stderr.close()
    assert "Traceback" not in err and "internal error" not in err, err
    return proc.returncode, err, time.monotonic() - t0, usage.ru_maxrss * 1024


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


@pytest.fixture()
def robot(tmp_path) -> Path:
    d = tmp_path / "robot"
    shutil.copytree(SERIAL_DIR, d)
    return d


def plan_args(task: Path, out: Path, *extra: str) -> list[str]:
    return ["plan", str(task), "--out", str(out), "--quiet", "--no-plots", *TOL0, *extra]


# ------------------------------------------------------------ a run made by an attacker
@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory) -> Path:
    """A run folder planned (N = 20) from a robot folder whose task name is a script
    payload and whose URDF draws one mesh from inside the folder and one from outside."""
    base = tmp_path_factory.mktemp("hostile")
    rob = base / "robot"
    shutil.copytree(SERIAL_DIR, rob)
    stl = (
        "solid {}\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\n"
        "vertex 0 0.1 0\nendloop\nendfacet\nendsolid\n"
    )
    (base / "secret.stl").write_text(stl.format("SECRET_OUTSIDE_42"))
    (rob / "inside.stl").write_text(stl.format("INSIDE_OK_7"))
    cyl = '<geometry><cylinder radius="0.025" length="0.5"/></geometry>'
    edit(rob / "robot.urdf", cyl, f'<geometry><mesh filename="{base / "secret.stl"}"/></geometry>')
    edit(rob / "robot.urdf", cyl, '<geometry><mesh filename="inside.stl"/></geometry>')
    edit(rob / "task.yaml", "name: serial_cart", "name: " + json.dumps(PAYLOAD))
    out = base / "run"
    code = main(
        ["plan", str(rob / "task.yaml"), "--out", str(out), "--quiet", "--no-plots", "--nodes", "20", *TOL0]
    )
    assert code == 0
    return out


def _embedded(page: str) -> bytes:
    """The bytes of every data: URL in a page (meshcat's scene commands)."""
    return b"".join(base64.b64decode(m) for m in re.findall(r'base64,([A-Za-z0-9+/=]+)"', page))


# ======================================================================= output paths
@pytest.mark.parametrize(
    "target", ["user_folder", "task_file", "under_file", "symlink", "failed_folder", "dot"]
)
def test_out_traps_are_refused_and_touch_nothing(robot, tmp_path, capsys, target):
    (tmp_path / "project").mkdir()
    (tmp_path / "project" / "main.c").write_text("int main() {}\n")
    (tmp_path / "notes.txt").write_text("keep me\n")
    run = tmp_path / "oldrun"
    ffplanner.write_run(_tiny_result(), run)
    (tmp_path / "link").symlink_to(run)
    (tmp_path / "x.failed").mkdir()
    (tmp_path / "x.failed" / "data.csv").write_text("1,2\n")
    out = {
        "user_folder": tmp_path / "project",
        "task_file": robot / "task.yaml",
        "under_file": tmp_path / "notes.txt" / "run",
        "symlink": tmp_path / "link",
        "failed_folder": tmp_path / "x",
        "dot": Path("."),
    }[target]
    before = snapshot(tmp_path)
    code, err = cli(capsys, *plan_args(robot / "task.yaml", out), limit=5)
    assert code == 2 and ("--out" in err or "diagnostics folder" in err), err
    assert err.count("\n") == 1
    assert snapshot(tmp_path) == before


def test_sweep_out_at_a_user_folder_is_refused_before_any_work(robot, tmp_path, capsys):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("\\documentclass{article}\n")
    before = snapshot(tmp_path)
    code, err = cli(
        capsys,
        "sweep",
        robot / "task.yaml",
        "--param",
        "nodes=20",
        "--threads",
        "--out",
        tmp_path / "mine",
        limit=5,
    )
    assert code == 2 and "not an ffplanner sweep folder" in err
    assert snapshot(tmp_path) == before


def test_view_html_does_not_replace_a_user_file(hostile_run, tmp_path, capsys):
    page = tmp_path / "index.html"
    page.write_text("<html>my homepage</html>\n")
    before = snapshot(tmp_path)
    code, err = cli(capsys, "view", hostile_run, "--html", page, limit=5)
    assert code == 2 and "never replaces" in err
    assert snapshot(tmp_path) == before


_TINY: list = []


def _tiny_result() -> ffplanner.Result:
    """A converged serial plan on 20 nodes (made once)."""
    if not _TINY:
        task = ffplanner.load_task(SERIAL_DIR / "task.yaml").override(nodes=20)
        if TOL0:
            task = task.override(tol=0)
        _TINY.append(ffplanner.plan(task))
    return _TINY[0]


def test_a_run_folder_is_replaced_and_stale_temporaries_are_cleaned(tmp_path):
    """The positive side: an ffplanner run folder may be replaced; a dead writer's
    temporary folder (pid in the name, marker inside) is removed, a stranger's kept."""
    dead = _dead_pid()
    stale = tmp_path / f".run.ffplanner-tmp.{dead}.0123456789ab"
    stale.mkdir()
    (stale / ".ffplanner-run").write_text('{"ffplanner": "run"}\n')
    stranger = tmp_path / f".x.ffplanner-tmp.{dead}.abcdefabcdef"
    stranger.mkdir()
    (stranger / "precious.txt").write_text("not ffplanner's\n")
    out = ffplanner.write_run(_tiny_result(), tmp_path / "run")
    first = (out / "result.npz").stat().st_ino
    ffplanner.write_run(_tiny_result(), out)
    assert (out / "result.npz").stat().st_ino != first  # replaced, complete
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["run", stranger.name])
    assert (stranger / "precious.txt").read_text() == "not ffplanner's\n"


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_concurrent_writers_each_leave_a_complete_folder(tmp_path):
    errors = []

    def write():
        try:
            ffplanner.write_run(_tiny_result(), tmp_path / "run")
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=write) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert errors == []
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert ffplanner.Result.load(tmp_path / "run" / "result.npz").converged


def test_sigterm_while_writing_leaves_nothing(robot, tmp_path):
    """SIGTERM as soon as the temporary folder appears (plots + playback being written):
    exit 143, no run folder, no temporary folder."""
    before = snapshot(tmp_path)
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ffplanner",
            "plan",
            str(robot / "task.yaml"),
            "--out",
            str(out),
            "--quiet",
            "--nodes",
            "20",
            *TOL0,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if any(".ffplanner-tmp." in p.name for p in tmp_path.iterdir()):
            proc.send_signal(signal.SIGTERM)
            break
        time.sleep(0.005)
    rc = proc.wait(30)
    err = proc.stderr.read()
    proc.stderr.close()
    assert "Traceback" not in err
    if rc == 0:  # the write finished before the signal: then the folder is complete
        pytest.skip("the run was written before SIGTERM arrived")
    assert rc == 128 + signal.SIGTERM, err
    assert snapshot(tmp_path) == before


def _in_mount(options: str, argv: list[str], tmp_path: Path) -> tuple[int, str, list[str]]:
    """Run ffplanner with ``tmp_path/mnt`` a tmpfs mounted with ``options`` in a private
    mount namespace (``unshare -m``: nothing changes outside the child)."""
    if os.geteuid() != 0 or not shutil.which("unshare"):
        pytest.skip("needs root and unshare to mount a small file system")
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    script = (
        f"mount -t tmpfs -o {options} tmpfs {mnt} && "
        f"{sys.executable} -m ffplanner {' '.join(map(str, argv))}; rc=$?; "
        f"ls -A {mnt}; exit $rc"
    )
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=120)
    if "mount:" in proc.stderr and "permission denied" in proc.stderr.lower():
        pytest.skip("mounting is not permitted here")
    return proc.returncode, proc.stderr, proc.stdout.split()


@pytest.mark.parametrize("options,code_name", [("size=48k", "ENOSPC"), ("ro", "EROFS")])
def test_full_and_read_only_file_systems_name_the_path(hostile_run, tmp_path, options, code_name):
    out = tmp_path / "mnt" / "run"
    task = hostile_run.parent / "robot" / "task.yaml"
    rc, err, left = _in_mount(
        options, ["plan", str(task), "--out", str(out), "--quiet", "--nodes", "20", *TOL0], tmp_path
    )
    assert rc == 2, err
    assert code_name in err and str(out) in err and "Traceback" not in err, err
    assert left == []  # nothing half-written in the file system


# ======================================================================= injection
def test_script_in_the_task_name_is_inert(hostile_run):
    page = (hostile_run / "playback.html").read_text()
    assert "<img src=x" not in page and "<script>document.title='PWNED2'" not in page
    assert "&lt;img src=x onerror=" in page  # shown as text
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', page).group(1)
    assert "'unsafe-inline'" not in csp.split("script-src")[1].split(";")[0]
    assert csp.count("'sha256-") == len(re.findall(r"<script(?:\s[^>]*)?>", page))


def test_csp_blocks_script_that_escaped_escaping(hostile_run, tmp_path):
    """In Chromium: the page's own script runs (it sets the title on #t=0.5), a payload
    spliced into the page raw (as if escaping had failed) does not."""
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("needs Debian's chromium")
    page = (hostile_run / "playback.html").read_text()
    i = page.rfind("</body>")
    spliced = tmp_path / "spliced.html"
    spliced.write_text(page[:i] + PAYLOAD + page[i:])
    t0 = time.monotonic()
    dom = subprocess.run(
        [
            chromium,
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--virtual-time-budget=5000",
            "--dump-dom",
            f"file://{spliced}#t=0.5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    assert time.monotonic() - t0 < 30
    title = re.search(r"<title>([^<]*)</title>", dom).group(1)
    assert title == "ffplanner playback t=0.5", title


def test_tampered_result_metadata_is_escaped(hostile_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(hostile_run, run)
    _rewrite_info(run / "result.npz", lambda info: info["meta"].update(problem="<svg onload=x>"))
    code, _ = cli(capsys, "view", run, "--html", tmp_path / "p.html", limit=20)
    assert code == 0
    page = (tmp_path / "p.html").read_text()
    assert "<svg onload" not in page and "&lt;svg onload=x&gt;" in page


def test_outside_mesh_is_not_embedded_without_the_flag(hostile_run, tmp_path, capsys, caplog):
    blob = _embedded((hostile_run / "playback.html").read_text())
    assert b"INSIDE_OK_7" in blob and b"SECRET_OUTSIDE_42" not in blob
    code, _ = cli(capsys, "view", hostile_run, "--html", tmp_path / "p.html", limit=20)
    assert code == 0 and "secret.stl" in caplog.text and "--allow-mesh-dir" in caplog.text
    code, _ = cli(
        capsys,
        "view",
        hostile_run,
        "--html",
        tmp_path / "q.html",
        "--allow-mesh-dir",
        hostile_run.parent,
        limit=20,
    )
    assert code == 0 and b"SECRET_OUTSIDE_42" in _embedded((tmp_path / "q.html").read_text())


def test_view_server_refuses_foreign_host_and_origin(hostile_run):
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    from ffplanner.viz.run_model import load_run
    from ffplanner.viz.server import PlaybackServer

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = PlaybackServer(load_run(hostile_run), port=port).start()
    try:

        def status(host: str) -> int:
            req = urllib.request.Request(f"http://127.0.0.1:{port}/static/", headers={"Host": host})
            try:
                with urllib.request.urlopen(req, timeout=5) as r:
                    assert "script-src" in r.headers["Content-Security-Policy"]
                    return r.status
            except urllib.error.HTTPError as e:
                return e.code

        assert status(f"127.0.0.1:{port}") == 200 and status(f"localhost:{port}") == 200
        assert status(f"attacker.example:{port}") == 403  # DNS rebinding
        assert status("127.0.0.1:80") == 403

        async def ws(origin: str) -> str:
            try:
                c = await websocket_connect(
                    HTTPRequest(f"ws://127.0.0.1:{port}/", headers={"Origin": origin})
                )
                c.close()
                return "open"
            except Exception as exc:  # noqa: BLE001 - the refusal is the result
                return str(exc)

        assert asyncio.run(ws(f"http://127.0.0.1:{port}")) == "open"
        assert "403" in asyncio.run(ws("http://attacker.example"))
    finally:
        server.close()


# ================================================================== bounded input
def test_alias_bomb_is_refused_in_bounded_time_and_memory(robot):
    bomb = "".join(f"b{i}: &b{i} [" + ", ".join([f"*b{i - 1}"] * 9) + "]\n" for i in range(1, 9))
    (robot / "task.yaml").write_text(
        "b0: &b0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
        + bomb
        + "name: *b8\n"
        + (robot / "task.yaml").read_text()
    )
    before = snapshot(robot)
    rc, err, dt, rss = sub(plan_args(robot / "task.yaml", robot.parent / "run"))
    assert rc == 2 and "alias" in err and dt < 20 and rss < 1 << 30, (err, dt, rss)
    assert snapshot(robot) == before and not (robot.parent / "run").exists()


@pytest.mark.parametrize("how", ["file", "flag"])
def test_a_billion_nodes_are_refused_before_allocation(robot, how):
    if how == "file":
        edit(robot / "task.yaml", "nodes: 100", "nodes: 1000000000")
        extra = []
    else:
        extra = ["--nodes", "100000000"]
    rc, err, dt, rss = sub(plan_args(robot / "task.yaml", robot.parent / "run", *extra))
    assert rc == 2 and "GiB" in err and "limit" in err and dt < 20 and rss < 1 << 30, err


@pytest.mark.parametrize(
    "file,old,new,field",
    [
        ("task.yaml", "start_angle: 180.0", "start_angle: 1.0e+300", "paths.tip.start_angle"),
        ("task.yaml", "radius: 1.0", "radius: 1e308", "paths.tip.radius"),
        ("task.yaml", "motion: 1.5", "motion: 1e-300", "horizon.motion"),
        ("system.yaml", "gravity: [0.0, 0.0, 0.0]", "gravity: [0.0, 0.0, 1e308]", "gravity[2]"),
        ("system.yaml", "stiffness: 50.0", "stiffness: 1e400", "passive.joint3.stiffness"),
        ("task.yaml", "nodes: 100", "nodes: 1" + "0" * 400, "horizon.nodes"),
        ("task.yaml", "name: serial_cart", "name: [" + "x, " * 20_000 + "x]", "name"),
    ],
    ids=["angle", "radius", "motion", "gravity", "stiffness", "nodes_10e400", "huge_value"],
)
def test_numbers_that_overflow_and_huge_values(robot, tmp_path, capsys, file, old, new, field):
    edit(robot / file, old, new)
    before = snapshot(tmp_path)
    code, err = cli(capsys, *plan_args(robot / "task.yaml", tmp_path / "run"), limit=10)
    assert code == 2 and field in err and len(err) < 2100, err[:300]
    assert snapshot(tmp_path) == before


def test_yaml_exponent_floats_are_numbers(robot):
    edit(robot / "task.yaml", "pre: 0.2", "pre: 2e-1")
    assert ffplanner.load_task(robot / "task.yaml").problem.reference.horizon.pre == 0.2


@pytest.mark.parametrize(
    "content",
    [b"t,x\n0,0\n0.5,nan\n1,1\n", b"t,x\n0,0\n\xff\xfe\x00\x01\n1,1\n", b"t,x\n0,0\n0.5,1e999\n1,1\n"],
)
def test_csv_paths_with_nan_or_binary(robot, tmp_path, capsys, content):
    (robot / "cart.csv").write_bytes(content)
    edit(
        robot / "task.yaml",
        "cart: {type: line, start: [-1.0], end: [1.0]}",
        "cart: {type: csv, file: cart.csv}",
    )
    code, err = cli(capsys, *plan_args(robot / "task.yaml", tmp_path / "run"), limit=10)
    assert code == 2 and "cart.csv" in err and "paths.cart.file" in err, err


def _rewrite_info(npz: Path, change) -> None:
    with np.load(npz) as z:
        d = dict(z)
    info = json.loads(str(d["info"]))
    change(info)
    d["info"] = np.array(json.dumps(info))
    npz.unlink()
    np.savez(npz, **d)


_BOMB: list[bytes] = []


def _zip_bomb(npz: Path) -> bytes:
    """``npz`` with ``q`` declared as 200 million zeros of which 671 MB are there: the
    archive says 1.6 GB, the file is under 1 MB (built once: deflating takes seconds)."""
    if _BOMB:
        return _BOMB[0]
    with np.load(npz) as z:
        d = dict(z)
    buf_zip = io.BytesIO()
    with zipfile.ZipFile(buf_zip, "w", zipfile.ZIP_DEFLATED) as zf:
        for k, v in d.items():
            if k != "q":
                buf = io.BytesIO()
                np.save(buf, v)
                zf.writestr(k + ".npy", buf.getvalue())
        with zf.open("q.npy", "w", force_zip64=True) as f:
            hdr = io.BytesIO()
            np.lib.format.write_array_header_1_0(
                hdr, {"descr": "<f8", "fortran_order": False, "shape": (200_000_000,)}
            )
            f.write(hdr.getvalue())
            for _ in range(40):
                f.write(bytes(1 << 24))
    _BOMB.append(buf_zip.getvalue())
    return _BOMB[0]


def _damage(kind: str, npz: Path) -> None:
    if kind == "truncated":
        npz.write_bytes(npz.read_bytes()[:3000])
        return
    if kind == "zip_bomb":
        npz.write_bytes(_zip_bomb(npz))
        return
    if kind == "status":
        _rewrite_info(npz, lambda info: info.update(status="excellent"))
        return
    with np.load(npz) as z:
        d = dict(z)
    if kind == "missing_key":
        del d["u"]
    elif kind == "wrong_shape":
        d["q"] = d["q"][:5]
    elif kind == "wrong_dtype":
        d["v"] = d["v"].astype(np.int32)
    elif kind == "nan_states":
        d["q"] = d["q"].copy()
        d["q"][7] = np.nan
    elif kind == "object_dtype":
        d["t"] = np.array([None, 1], dtype=object)
    npz.unlink()
    np.savez(npz, **d)


DAMAGE = [
    "truncated",
    "missing_key",
    "wrong_shape",
    "wrong_dtype",
    "status",
    "nan_states",
    "object_dtype",
    "zip_bomb",
]


@pytest.mark.parametrize("kind", DAMAGE)
@pytest.mark.parametrize("command", ["replay", "plot", "view"])
def test_damaged_results_are_clear_errors(hostile_run, tmp_path, capsys, kind, command):
    run = tmp_path / "run"
    shutil.copytree(hostile_run, run)
    _damage(kind, run / "result.npz")
    before = snapshot(tmp_path)
    argv = {
        "replay": ["replay", run, "--no-plot"],
        "plot": ["plot", run],
        "view": ["view", run, "--html", tmp_path / "p.html"],
    }[command]
    code, err = cli(capsys, *argv, limit=10)
    assert code == 2 and "result.npz" in err and "not a usable ffplanner result" in err, err
    assert snapshot(tmp_path) == before


def test_zip_bomb_stays_within_memory(hostile_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(hostile_run, run)
    _damage("zip_bomb", run / "result.npz")
    rc, err, dt, rss = sub(["replay", run, "--no-plot"])
    assert rc == 2 and "decompress" in err and dt < 20 and rss < 1 << 30, (err, dt, rss)


# ================================================================= URDF physics
@pytest.mark.parametrize(
    "old,new,words",
    [
        ('<mass value="6.875"/>', '<mass value="nan"/>', ["link 'arm1'", "mass value", "finite"]),
        ('<mass value="6.875"/>', '<mass value="-2"/>', ["link 'arm1'", "negative"]),
        (
            '<inertia ixx="0.5743" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.5743"/>',
            '<inertia ixx="0.5743" ixy="0.9" ixz="0" iyy="0.0001" iyz="0" izz="0.5743"/>',
            ["link 'arm1'", "negative principal moment"],
        ),
        (
            '<inertia ixx="0.5743" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.5743"/>',
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.5743"/>',
            ["link 'arm1'", "triangle inequality"],
        ),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', ["joint 'joint1'", "axis is zero"]),
        (
            '<link name="tip"/>',
            '<link name="tip"/><joint name="back" type="fixed"><parent '
            'link="arm3"/><child link="arm1"/></joint>',
            ["kinematic loop", "arm1", "closures"],
        ),
    ],
)
def test_physically_invalid_urdfs(robot, tmp_path, capsys, old, new, words):
    edit(robot / "robot.urdf", old, new)
    before = snapshot(tmp_path)
    code, err = cli(capsys, *plan_args(robot / "task.yaml", tmp_path / "run"), limit=10)
    assert code == 2 and "robot.urdf" in err, err
    for w in words:
        assert w in err, (w, err)
    assert snapshot(tmp_path) == before


def test_a_lone_massless_moving_link_is_refused(robot, tmp_path, capsys):
    text = (robot / "robot.urdf").read_text()
    i = text.index('<link name="arm3">')
    j = text.index("</inertial>", i) + len("</inertial>")
    (robot / "robot.urdf").write_text(text[:i] + '<link name="arm3">' + text[j:])
    code, err = cli(capsys, *plan_args(robot / "task.yaml", tmp_path / "run"), limit=10)
    assert code == 2 and "joint 'joint3'" in err and "moves no mass" in err, err


# ======================================================================= scheduler
def test_scheduler_that_never_answers_times_out(robot, tmp_path, capsys):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    held = []
    stop = threading.Event()

    def accept():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except OSError:
                pass

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    try:
        t0 = time.monotonic()
        code, err = cli(
            capsys,
            "sweep",
            robot / "task.yaml",
            "--param",
            "nodes=20",
            "--scheduler",
            f"tcp://127.0.0.1:{srv.getsockname()[1]}",
            "--timeout",
            "2",
            "--out",
            tmp_path / "sw",
            limit=15,
        )
        assert code == 2 and "cannot reach the Dask scheduler" in err
        assert time.monotonic() - t0 < 10
        assert not (tmp_path / "sw").exists()
    finally:
        stop.set()
        t.join()
        for c in held:
            c.close()
        srv.close()


# ====================================================================== hypothesis
FAST = settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))


@FAST
@given(st.data())
def test_mutated_result_files(hostile_run, data):
    """Flipped bytes or a cut anywhere in result.npz: Result.load either refuses with an
    FFPlannerError or returns finite arrays."""
    raw = bytearray((hostile_run / "result.npz").read_bytes())
    if data.draw(st.booleans()):
        raw = raw[: data.draw(st.integers(0, len(raw)))]
    else:
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "result.npz"
        p.write_bytes(bytes(raw))
        try:
            r = ffplanner.Result.load(p)
        except FFPlannerError as exc:
            assert str(exc)
        else:
            assert all(np.all(np.isfinite(getattr(r, k))) for k in ("t", "q", "v", "u"))


NUMBER_TEXT = st.one_of(
    st.sampled_from(
        ["nan", "inf", "-inf", "-1", "0", "1e308", "1e400", "-0", "abc", "", "1 2", "0x10", "1e-320"]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
URDF_TEXT = (SERIAL_DIR / "robot.urdf").read_text()
URDF_NUMBERS = [m.span(1) for m in re.finditer(r'(?:value|ixx|iyy|izz|ixy|xyz)="([^"]*)"', URDF_TEXT)]


@FAST
@given(st.sampled_from(URDF_NUMBERS), NUMBER_TEXT)
def test_mutated_urdf_numbers(span, text):
    """Any number of the URDF replaced by junk: the system loads or is a clear error."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        shutil.copy(SERIAL_DIR / "system.yaml", d / "system.yaml")
        (d / "robot.urdf").write_text(URDF_TEXT[: span[0]] + text + URDF_TEXT[span[1] :])
        try:
            s = ffplanner.System.from_file(d / "system.yaml")
        except FFPlannerError as exc:
            assert str(exc)
        else:
            assert all(np.isfinite(i.mass) for i in s.model.inertias)


TASK_TEXT = (SERIAL_DIR / "task.yaml").read_text()
_BODY = TASK_TEXT.index("name:")  # after the comment lines
TASK_NUMBERS = [
    m.span(1)
    for m in re.finditer(r"(?<![\w.])(-?\d+\.\d+(?:e-?\d+)?|\d+)(?![\w.])", TASK_TEXT)
    if m.start() > _BODY
]


@FAST
@given(st.sampled_from(TASK_NUMBERS), NUMBER_TEXT)
def test_mutated_task_numbers(span, text):
    """Any number of the task replaced by junk: the task loads or is a clear error."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        for f in ("system.yaml", "robot.urdf"):
            shutil.copy(SERIAL_DIR / f, d / f)
        (d / "task.yaml").write_text(TASK_TEXT[: span[0]] + text + TASK_TEXT[span[1] :])
        try:
            ffplanner.load_task(d / "task.yaml")
        except FFPlannerError as exc:
            assert str(exc)


def test_errno_names_survive(tmp_path):
    """An I/O error while writing becomes an OutputError that names the path and errno."""
    from ffplanner.run.runfolder import io_error

    e = io_error(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "x"), tmp_path / "run")
    assert "ENOSPC" in str(e) and str(tmp_path / "run") in str(e) and e.errno == errno.ENOSPC
