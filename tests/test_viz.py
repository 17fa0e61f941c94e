"""meshcat playback: scene content, exported page, live server, CLI, bad input."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from _viz_helpers import animation_tracks, decode, free_port, port_is_free

from ffplanner import FFPlannerError
from ffplanner.cli import main
from ffplanner.viz.page import offline_visualizer, write_playback_html
from ffplanner.viz.run_model import frame_positions, joint_placements, load_run, output_paths, robot_models
from ffplanner.viz.scene import FPS
from ffplanner.viz.server import PlaybackServer

T_END = 2.0  # serial reference horizon [s]


@pytest.fixture(scope="module")
def scene_commands(serial_run):
    vis = offline_visualizer()
    from ffplanner.viz.scene import build_scene

    build_scene(vis, serial_run)
    return decode(vis.window.messages())


# --------------------------------------------------------------------------- kinematics
def test_placements_reproduce_the_outputs(serial_run):
    model, _ = robot_models(serial_run)
    P = joint_placements(serial_run, model)
    assert P.shape == (len(serial_run.t), model.njoints, 4, 4)
    tip = frame_positions(model, P, "tip")
    cart = frame_positions(model, P, "cart")
    # serial_run.y was computed by the planner's System.output, an independent code path
    np.testing.assert_allclose(cart[:, 0], serial_run.y[:, 0], atol=1e-12)
    np.testing.assert_allclose(tip[:, :2], serial_run.y[:, 1:3], atol=1e-12)
    np.testing.assert_allclose(tip[:, 2], 0.0, atol=1e-12)


def test_desired_path_is_the_reference(serial_run):
    model, _ = robot_models(serial_run)
    paths = output_paths(serial_run, model, joint_placements(serial_run, model))
    assert set(paths) == {"cart", "tip"}
    desired, achieved = paths["tip"]
    np.testing.assert_array_equal(desired[:, :2], serial_run.y_des[:, 1:3])
    # the reference case: upper half circle of centre (0, -1.5) m, radius 1 m
    np.testing.assert_allclose(np.hypot(desired[:, 0], desired[:, 1] + 1.5), 1.0, atol=1e-12)
    assert np.max(np.abs(achieved[:, :2] - desired[:, :2])) < 1e-9


def test_absolute_coordinates_place_bodies_from_their_poses(serial_run):
    """A result in absolute coordinates (x, y, theta per body) gives the same placements."""
    model, _ = robot_models(serial_run)
    P = joint_placements(serial_run, model)
    links = ["cart", "arm1", "arm2", "arm3"]
    cols, names = [], []
    for link in links:
        f = model.frames[model.getFrameId(link)]
        oMf = P[:, f.parentJoint] @ f.placement.homogeneous
        cols += [oMf[:, 0, 3], oMf[:, 1, 3], np.arctan2(oMf[:, 1, 0], oMf[:, 0, 0])]
        names += [f"{link}.x", f"{link}.y", f"{link}.theta"]
    q_abs = np.column_stack(cols)
    absolute = dataclasses.replace(
        serial_run,
        q=q_abs,
        coordinate_names=names,
        info=dataclasses.replace(serial_run.info, formulation="absolute"),
    )
    P_abs = joint_placements(absolute, model)
    np.testing.assert_allclose(P_abs, P, atol=1e-12)


def test_unknown_coordinate_layout_is_a_clear_error(serial_run):
    model, _ = robot_models(serial_run)
    bad = dataclasses.replace(serial_run, q=serial_run.q[:, :3], coordinate_names=["a", "b", "c"])
    with pytest.raises(FFPlannerError, match="3 coordinates .* nq = 4"):
        joint_placements(bad, model)


# ------------------------------------------------------------------------------- scene
def test_scene_has_urdf_visuals_lines_and_whole_horizon_animation(serial_run, scene_commands):
    objects = [c for c in scene_commands if c["type"] == "set_object"]
    geoms = [c["object"]["geometries"][0]["type"] for c in objects if c["object"].get("geometries")]
    # URDF visuals: rail and 3 arms are cylinders, the cart a box
    assert geoms.count("CylinderGeometry") == 4
    assert geoms.count("BoxGeometry") == 1
    lines = [c["path"] for c in objects if c["object"]["object"]["type"] == "Line"]
    assert sorted(lines) == sorted(
        f"/meshcat/ffplanner/paths/{o}/{k}" for o in ("cart", "tip") for k in ("desired", "achieved")
    )
    tracks = animation_tracks(scene_commands)
    arm3 = tracks["/meshcat/ffplanner/robot/joint3"]
    np.testing.assert_allclose(arm3["times"], serial_run.t - serial_run.t[0], atol=1e-9)
    assert arm3["times"][-1] == pytest.approx(T_END)  # pre- and post-actuation included
    model, _ = robot_models(serial_run)
    P = joint_placements(serial_run, model)
    np.testing.assert_allclose(arm3["position"], P[:, model.getJointId("joint3"), :3, 3], atol=1e-6)
    assert FPS > 0


def test_urdf_without_visuals_gets_link_geometry(serial_run, tmp_path):
    from ffplanner.viz.scene import build_scene

    text = Path(serial_run.info.urdf).read_text()
    bare = tmp_path / "bare.urdf"
    bare.write_text(re.sub(r"<visual>.*?</visual>", "", text, flags=re.S))
    res = dataclasses.replace(serial_run, info=dataclasses.replace(serial_run.info, urdf=str(bare)))
    vis = offline_visualizer()
    build_scene(vis, res)
    cmds = decode(vis.window.messages())
    links = [c for c in cmds if c["type"] == "set_object" and "/link_" in c["path"]]
    # segments: arm1 (joint1 -> joint2, 1 m), arm2 (joint2 -> joint3, 0.5 m), arm3 (joint3 -> tip)
    heights = sorted(c["object"]["geometries"][0]["height"] for c in links)
    np.testing.assert_allclose(heights, [0.5, 0.5, 1.0])
    spheres = [c for c in cmds if c["type"] == "set_object" and c["path"].endswith("/joint")]
    assert len(spheres) == 4


def test_loop_closures_are_drawn_at_both_frames(serial_run):
    from ffplanner.viz.scene import build_scene

    # a closure between two frames that coincide (joint3 frame and arm3 body): markers coincide
    res = dataclasses.replace(
        serial_run,
        info=dataclasses.replace(
            serial_run.info, closures=[{"name": "c", "frames": ["joint3", "arm3"]}, ["cart", "tip"]]
        ),
    )
    vis = offline_visualizer()
    build_scene(vis, res)
    tracks = animation_tracks(decode(vis.window.messages()))
    model, _ = robot_models(serial_run)
    P = joint_placements(serial_run, model)
    a = tracks["/meshcat/ffplanner/closures/0_joint3_arm3/a"]["position"]
    b = tracks["/meshcat/ffplanner/closures/0_joint3_arm3/b"]["position"]
    np.testing.assert_allclose(a, frame_positions(model, P, "joint3"), atol=1e-6)
    np.testing.assert_allclose(b, a, atol=1e-6)
    tip = tracks["/meshcat/ffplanner/closures/1_cart_tip/b"]["position"]
    np.testing.assert_allclose(tip[:, :2], serial_run.y[:, 1:3], atol=1e-6)


# -------------------------------------------------------------------------------- page
def test_plan_writes_a_self_contained_playback_page(serial_run_dir):
    page = (serial_run_dir / "playback.html").read_text()
    assert len(page) > 100_000 and "MeshCat.Viewer" in page and "set_animation" not in page[:100]
    # no resource is loaded from the network: every URL in the page is a data: URL or
    # an XML namespace name (never fetched)
    # (the viewer library's own websocket URL is only used by viewer.connect(), never called)
    urls = set(re.findall(r"(?:https?|wss?):?//[^\s\"'<>)]+", page))
    allowed = ("http://www.w3.org/", "ws://${location.host}")
    assert {u for u in urls if not u.startswith(allowed)} == set(), urls
    assert "viewer.connect(" not in page
    for attr in re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)""", page):
        assert attr.startswith(("data:", "#", "javascript:")), attr
    fetched = re.findall(r"""fetch\(\s*["']([^"']{0,30})""", page)
    assert fetched and all(f.startswith("data:") for f in fetched)


def test_write_playback_html_is_atomic_and_readable(serial_run, tmp_path):
    out = write_playback_html(tmp_path / "sub" / "p.html", serial_run)
    assert out.is_file() and os.stat(out).st_mode & 0o044 == 0o044
    assert [p.name for p in out.parent.iterdir()] == ["p.html"]


def test_view_html_option_writes_the_page(serial_run_dir, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert main(["view", str(serial_run_dir), "--html", str(out)]) == 0
    assert out.stat().st_size > 100_000
    assert str(out) in capsys.readouterr().out


# ------------------------------------------------------------------------- bad input
def test_missing_and_incomplete_run_folders(tmp_path, capsys):
    with pytest.raises(FFPlannerError, match="no such run folder"):
        load_run(tmp_path / "absent")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "summary.json").write_text("{}")
    with pytest.raises(FFPlannerError, match="incomplete run folder, missing result.npz"):
        load_run(tmp_path / "half")
    (tmp_path / "file").write_text("x")
    with pytest.raises(FFPlannerError, match="not a folder"):
        load_run(tmp_path / "file")
    assert main(["view", str(tmp_path / "half")]) == 2
    assert "missing result.npz" in capsys.readouterr().err


def test_port_in_use_is_a_clear_error(serial_run):
    port = free_port()
    with PlaybackServer(serial_run, port=port):
        with pytest.raises(FFPlannerError, match=rf"127\.0\.0\.1:{port}.*in use.*--port"):
            PlaybackServer(serial_run, port=port).start()
    assert port_is_free(port)


# ------------------------------------------------------------------------ live server
async def _receive_scene(url: str, expected: int | None = None, timeout: float = 10.0) -> list[bytes]:
    """The messages a meshcat viewer receives on connecting: ``expected`` of them, or all
    that arrive until the socket stays silent for 1 s."""
    from tornado.websocket import websocket_connect

    conn = await asyncio.wait_for(websocket_connect(url), timeout)
    got = []
    try:
        while expected is None or len(got) < expected:
            try:
                msg = await asyncio.wait_for(conn.read_message(), timeout if not got or expected else 1.0)
            except TimeoutError:
                if expected is None:
                    break
                raise
            if msg is None:
                break
            got.append(msg)
    finally:
        conn.close()
    return got


def test_live_server_serves_viewer_and_scene_then_releases_port(serial_run):
    server = PlaybackServer(serial_run, port=free_port()).start()
    try:
        assert server.url.startswith("http://127.0.0.1:")
        bound = {sock.getsockname()[0] for sock in server._server._sockets.values()}
        assert bound == {"127.0.0.1"}  # this machine only unless --host says otherwise
        page = urllib.request.urlopen(server.url, timeout=10).read().decode()
        assert "MeshCat.Viewer" in page and "viewer.connect()" in page and "ffplannerSeek" in page
        js = urllib.request.urlopen(server.url + "main.min.js", timeout=10).read()
        assert len(js) > 100_000
        expected = len(server._messages)
        got = asyncio.run(_receive_scene(f"ws://127.0.0.1:{server.port}/", expected))
        assert got == server._messages
        assert any(c["type"] == "set_animation" for c in decode(got))
    finally:
        server.close()
    assert port_is_free(server.port)


@pytest.mark.slow  # over a second: not in the edit loop's fast subset
def test_view_command_serves_until_interrupted(serial_run_dir):
    port = free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "ffplanner", "view", str(serial_run_dir), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        m = re.search(r"(http://127\.0\.0\.1:\d+/static/)", line)
        assert m, (line, proc.poll())
        url = m.group(1)
        assert f":{port}/" in url
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "MeshCat.Viewer" in page
        kinds = [c["type"] for c in decode(asyncio.run(_receive_scene(f"ws://127.0.0.1:{port}/")))]
        assert kinds.count("set_animation") == 1 and kinds.count("set_object") >= 9
        children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
        if children.exists():  # the view command starts no server process of its own
            assert children.read_text().split() == []
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=20)
        assert rc == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    deadline = time.monotonic() + 5
    while not port_is_free(port) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert port_is_free(port)
