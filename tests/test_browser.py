"""The exported playback page in a real browser: headless Chromium, WebGL via SwiftShader.

Needs Debian's ``chromium`` (``apt-get install chromium``; ``.ci/run`` installs it). Without
it this test FAILS on purpose: the playback is only proven by rendering it.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ffplanner.viz.run_model import load_run

# a slow module: left out of the fast subset (pytest -m "not slow")
pytestmark = pytest.mark.slow

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
#: quieten the browser's own background traffic (the page's requests are what is tested)
QUIET_FLAGS = [
    "--no-pings",
    "--disable-domain-reliability",
    "--disable-client-side-phishing-detection",
    "--disable-default-apps",
    "--disable-features=NetworkTimeServiceQuerying,OptimizationHints,MediaRouter,AutofillServerCommunication",
]
#: requests Chromium itself makes (clock check, component updater, sign-in) whatever the page
BROWSER_OWN = (
    "GET http://clients2.google.com/time/",
    "CONNECT update.googleapis.com:443 ",
    "POST http://update.googleapis.com/service/update2/",
    "CONNECT accounts.google.com:443 ",
    "CONNECT clients2.google.com:443 ",
)
SIZE = (800, 600)
TIMES = (0.3, 1.2)  # [s]: early in the motion (tip on the left), late (tip on the right)


def chromium() -> str:
    path = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    if path is None:
        pytest.fail(
            "headless Chromium is required for the browser test: install Debian's 'chromium' "
            "(apt-get install -y chromium)"
        )
    return path


class RecordingProxy:
    """An HTTP proxy on 127.0.0.1 that records every request line and answers 502: the
    browser is pointed at it for all hosts (loopback included), so any network request
    the page makes shows up in ``requests``."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.requests: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(2)
                try:
                    line = conn.recv(4096).split(b"\r\n", 1)[0].decode(errors="replace")
                    conn.sendall(b"HTTP/1.1 502 Bad Gateway\r\nContent-Length: 0\r\n\r\n")
                except OSError:
                    line = "(unreadable)"
                self.requests.append(line)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


def _group_ends(pgid: int, within: float = 5.0) -> bool:
    """Whether the process group ``pgid`` (the browser and its helpers) is gone within ``within`` s."""
    deadline = time.monotonic() + within
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)


def screenshot(
    page: Path, t: float, out: Path, proxy: RecordingProxy, profile: Path
) -> tuple[np.ndarray, str]:
    """Screenshot of ``page`` paused at animation time ``t`` [s], as an (H, W, 3) array in
    [0, 1], and the page's DOM at that moment (``--dump-dom``: its title tells whether the
    page's script had sought to ``t``)."""
    import matplotlib.image as mpimg

    args = [
        chromium(),
        *CHROMIUM_FLAGS,
        *QUIET_FLAGS,
        f"--user-data-dir={profile}",
        f"--window-size={SIZE[0]},{SIZE[1]}",
        "--hide-scrollbars",
        f"--proxy-server=http://127.0.0.1:{proxy.port}",
        "--proxy-bypass-list=<-loopback>",
        "--virtual-time-budget=4000",
        f"--screenshot={out}",
        "--dump-dom",
        f"{page.as_uri()}#t={t}",
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        dom, err = proc.communicate(timeout=60)
        assert _group_ends(proc.pid), "chromium left processes behind"
    finally:
        if proc.poll() is None or not _group_ends(proc.pid, 0.0):  # never leave a browser behind
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert out.is_file(), f"chromium wrote no screenshot (exit {proc.returncode}): {err[-2000:]!r}"
    return mpimg.imread(out)[..., :3], dom.decode(errors="replace")


def _arm_masks(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of the blue arms 1-2 and of the orange passive arm 3 (URDF colours, shaded)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    blue = (b > r + 0.25) & (b > g + 0.1)
    orange = (r > 0.6) & (r > g + 0.2) & (g > b + 0.15) & (b < 0.4)
    return blue, orange


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of pixels that differ between two screenshots."""
    return float(np.any(np.abs(a - b) > 0.1, axis=-1).mean())


def _drawn_screenshot(
    page: Path, t: float, tmp: Path, proxy: RecordingProxy, attempts: int = 3
) -> np.ndarray:
    """A screenshot of the scene drawn at time ``t``: SwiftShader on a loaded 2-core
    machine can miss the virtual-time budget, and the picture is then taken before the
    page's script has decoded the scene and sought to ``t`` (two failures of the
    drawn-and-moves test in about fifteen suite runs: once no arms, once both times at the
    same pose). Such a picture is taken again, at most ``attempts`` times, judged by the
    page's own signal (its title names the time it sought to) and by the arms' pixels; a
    page that never gets there still fails the test."""
    for i in range(attempts):
        img, dom = screenshot(page, t, tmp / f"t{t}-{i}.png", proxy, tmp / f"profile{t}-{i}")
        blue, orange = _arm_masks(img)
        if f"ffplanner playback t={t}<" in dom and blue.sum() > 800 and orange.sum() > 200:
            break
    return img


@pytest.fixture(scope="module")
def shots(tmp_path_factory, serial_run_dir):
    chromium()
    run = serial_run_dir
    page = run / "playback.html"
    tmp = tmp_path_factory.mktemp("browser")
    proxy, control = RecordingProxy(), RecordingProxy()
    try:
        imgs = {t: _drawn_screenshot(page, t, tmp, proxy) for t in TIMES}
        # on a loaded machine the page's signal can come before the pose is drawn, so the
        # later time shows the start pose: retake it (a page that never moves still fails)
        for i in range(3):
            if _changed(imgs[TIMES[0]], imgs[TIMES[1]]) > 0.003:
                break
            retry = tmp / f"retry{i}"
            retry.mkdir()
            imgs[TIMES[1]] = _drawn_screenshot(page, TIMES[1], retry, proxy)
        # control: a page that does load something from the network is caught by the proxy
        leaky = tmp / "leaky.html"
        leaky.write_text('<html><body><img src="http://ffplanner-test.invalid/pixel.png"></body></html>')
        screenshot(leaky, 0.0, tmp / "leaky.png", control, tmp / "profile-leaky")
    finally:
        proxy.close()
        control.close()
    return imgs, proxy.requests, control.requests, load_run(run)


def _page_requests(requests: list[str]) -> list[str]:
    # '' is a connection closed before any byte was sent (Chromium's speculative
    # preconnect, seen once): it names no resource and transfers nothing
    return [r for r in requests if r and not r.startswith(BROWSER_OWN)]


def test_robot_is_drawn_and_moves(shots):
    imgs, _, _, result = shots
    centroids = {}
    for t, img in imgs.items():
        assert img.shape[:2] == (SIZE[1], SIZE[0])
        blue, orange = _arm_masks(img)
        assert blue.sum() > 800, f"t = {t}: arms 1-2 not drawn ({blue.sum()} blue pixels)"
        assert orange.sum() > 200, f"t = {t}: passive arm 3 not drawn ({orange.sum()} orange pixels)"
        ys, xs = np.nonzero(orange)
        centroids[t] = (xs.mean(), ys.mean())
        # the machine is in the middle of the view (the camera frames the scene)
        assert SIZE[0] * 0.15 < xs.mean() < SIZE[0] * 0.85 and SIZE[1] * 0.1 < ys.mean() < SIZE[1] * 0.9
    a, b = (imgs[t] for t in TIMES)
    assert _changed(a, b) > 0.003, "the two animation times render the same picture"
    # the tip moves from left to right along the half circle: so does arm 3 on screen (top view)
    tip_x = [float(np.interp(t, result.t, result.y[:, 1])) for t in TIMES]
    assert tip_x[1] - tip_x[0] > 0.5
    assert centroids[TIMES[1]][0] - centroids[TIMES[0]][0] > 40


def test_page_makes_no_network_request(shots):
    _, requests, control, _ = shots
    assert any("ffplanner-test.invalid/pixel.png" in r for r in control), (
        f"the recording proxy missed the control page's request: {control}"
    )
    assert _page_requests(requests) == [], f"the playback page made network requests: {requests}"


# ------------------------------------------------------------------ a meshed robot
def _project(points: np.ndarray, view: dict, size=SIZE, fov: float = 75.0) -> np.ndarray:
    """Pixel coordinates (x right, y down) of world points [m] in the page's camera: the
    view the page's script sets (meshcat world z up -> three.js y up), meshcat's 75 deg
    vertical field of view, the window's aspect."""

    def three(p):
        p = np.atleast_2d(p)
        return np.column_stack([p[:, 0], p[:, 2], -p[:, 1]])

    eye, target = three(view["position"])[0], three(view["target"])[0]
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rel = three(points) - eye
    x, y, z = rel @ r, rel @ u, rel @ f
    k = 1.0 / np.tan(np.radians(fov) / 2)
    aspect = size[0] / size[1]
    return np.column_stack([(x * k / (z * aspect) + 1) / 2 * size[0], (1 - y * k / z) / 2 * size[1]])


def test_meshed_robot_shows_desired_and_achieved_markers_at_the_tool(tmp_path):
    """The UR5 (COLLADA meshes) at two times: red (achieved) and green (desired) marker
    pixels crowd around the tool's projected place and move with it."""
    from test_playback_outputs import guess_result  # tests/ is on the path (conftest)

    import ffplanner
    from ffplanner.viz.page import offline_visualizer, write_playback_html
    from ffplanner.viz.scene import build_scene, camera_view

    root = Path(__file__).resolve().parents[1]
    task = ffplanner.load_task(root / "robots" / "ur5_static" / "task.yaml").override(tol=0)
    result = guess_result(task)
    page = write_playback_html(tmp_path / "playback.html", result)
    assert page.stat().st_size < 3_000_000
    scene = build_scene(offline_visualizer(), result)
    view = camera_view(scene)
    proxy = RecordingProxy()
    try:
        for t in (0.35, 1.25):
            tool = np.array(
                [np.interp(t, result.t - result.t[0], scene.markers["tool"].achieved[:, i]) for i in range(3)]
            )
            px, py = _project(tool, view)[0]
            ys, xs = np.mgrid[0 : SIZE[1], 0 : SIZE[0]]
            near = np.hypot(xs - px, ys - py) < 40
            # on a loaded machine WebGL may draw a frame of the seek late: retake before
            # judging (a page whose markers are elsewhere fails every take)
            for take in range(3):
                shot = tmp_path / f"ur5-{t}-{take}.png"
                img, dom = screenshot(page, t, shot, proxy, tmp_path / f"p{t}-{take}")
                assert f"ffplanner playback t={t}<" in dom
                r, g, b = img[..., 0], img[..., 1], img[..., 2]
                red = (r > 0.6) & (g < 0.35) & (b < 0.35)
                green = (g > 0.45) & (r < 0.35) & (b < 0.45)
                if red[near].sum() > 15 and green[near].sum() > 5 and red[near].sum() > 0.3 * red.sum():
                    break
            assert red[near].sum() > 15, f"t = {t}: no achieved marker at the tool ({px:.0f}, {py:.0f})"
            assert green[near].sum() > 5, f"t = {t}: no desired marker at the tool ({px:.0f}, {py:.0f})"
            # and the marker colours are concentrated there, not spread over the view
            assert red[near].sum() > 0.3 * red.sum()
    finally:
        proxy.close()
    assert _page_requests(proxy.requests) == []
