"""The self-contained playback page (``playback.html``): meshcat's scene recorded in
process and exported with ``Visualizer.static_html()``, with a legend, a content
security policy that admits only its own scripts, and ``#t=1.25`` in the URL to pause at
a time [s]."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import logging
import re
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ffplanner.errors import FFPlannerError
from ffplanner.run.result import Result

if TYPE_CHECKING:  # imported lazily at run time (see above)
    pass

from ffplanner.viz.scene import Scene, build_scene, camera_view, meshcat_server

_log = logging.getLogger(__name__)


# ------------------------------------------------------------------- offline recording
class _Capture:
    """Stands in for the zmq socket of meshcat's server bridge: keeps the last reply."""

    def __init__(self) -> None:
        self.reply = b""

    def send(self, data: bytes) -> None:
        self.reply = data


class OfflineWindow:
    """A meshcat ``ViewerWindow`` that records the scene in-process: no server, no port.

    The commands go through meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``)
    into its scene tree, so ``Visualizer.static_html()`` returns exactly what a running
    meshcat server would export.
    """

    def __init__(self) -> None:
        self.tree = meshcat_server().SceneTree()
        self.websocket_pool: set = set()
        self.zmq_socket = _Capture()
        self.web_url = None

    def forward_to_websockets(self, frames) -> None:  # no viewers attached
        pass

    def _handle(self, frames: list[bytes]) -> bytes:
        meshcat_server().ZMQWebSocketBridge.handle_zmq(self, frames)
        return self.zmq_socket.reply

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        reply = self._handle([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])
        if reply != b"ok":
            raise FFPlannerError(f"meshcat rejected a {data['type']} command: {reply!r}")

    def get_scene(self) -> str:
        return self._handle([b"get_scene"]).decode("utf-8")

    def messages(self) -> list[bytes]:
        """The scene as meshcat websocket messages, in the order a server sends them."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def close(self) -> None:
        pass


def offline_visualizer():
    """A ``meshcat.Visualizer`` recording into an :class:`OfflineWindow`."""
    meshcat_server()
    import meshcat

    return meshcat.Visualizer(window=OfflineWindow())


#: legend added to the viewer page (``title`` is HTML-escaped text)
_PAGE_LEGEND = """
<div id="ffplanner-legend" style="position:fixed;left:8px;bottom:8px;font:12px sans-serif;
 background:rgba(255,255,255,0.8);padding:4px 6px;border-radius:3px">%(title)s<br>
 <span style="color:#1a9e3a">&#9644;</span> desired path &nbsp;
 <span style="color:#d62728">&#9644; &bull;</span> achieved output (dots: time nodes)<br>
 now: <span style="color:#d62728">&#9679;</span> achieved, <span style="color:#1a9e3a">&#9711;</span>
 desired position; orientations as triads (pale: desired)
 &nbsp; <code>#t=1.2</code> in the URL: pause at t = 1.2 s</div>
"""

#: script added to the viewer page: camera framing, ``#t=SECONDS`` seeking (``view`` is
#: JSON with ``<``, ``>``, ``&`` escaped, so no text can close the script element)
_PAGE_SCRIPT = """
(function () {
  var view = %(view)s;   /* meshcat world frame, z up */
  function three(p) { return [p[0], p[2], -p[1]]; }   /* three.js world frame, y up */
  function wanted() {
    var m = /(?:^|[#&?])t=([-+0-9.eE]+)/.exec(location.hash.slice(1) + "&" + location.search.slice(1));
    return m ? parseFloat(m[1]) : null;
  }
  function seek() {
    var t = wanted(), a = viewer.animator;
    if (t === null || !a.actions.length) return;
    a.pause();
    a.seek(t);
    a.display_progress(t);
    document.title = "ffplanner playback t=" + t;
    window.ffplannerSeek = t;
  }
  function setup(tries) {
    if (!viewer.animator.actions.length) {   /* scene commands still being decoded */
      if (tries < 3000) setTimeout(function () { setup(tries + 1); }, 10);
      return;
    }
    var tg = three(view.target), ps = three(view.position);
    viewer.camera.position.set(ps[0], ps[1], ps[2]);
    viewer.controls.target.set(tg[0], tg[1], tg[2]);
    viewer.controls.update();
    seek();
    viewer.set_dirty();
    window.ffplannerReady = true;
  }
  window.addEventListener("hashchange", seek);
  setup(0);
})();
"""


def _title(result: Result) -> str:
    """The legend's first line as HTML: the problem name (untrusted: from the task file or
    a result file) escaped, at most 120 characters of it."""
    name = html.escape(str(result.info.problem or "")[:120], quote=True)
    return (
        f"ffplanner &middot; {name} &middot; J = "
        f"{result.objective:.6g} &middot; T = {float(result.t[-1] - result.t[0]):.3g} s"
    )


def script_json(obj: Any) -> str:
    """JSON that is safe inside a ``<script>`` element (``<``, ``>``, ``&`` as escapes)."""
    return json.dumps(obj).replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _script_hashes(page: str, *extra: str) -> list[str]:
    """CSP source expressions (``'sha256-...'``) of the page's inline scripts and ``extra``."""
    bodies = re.findall(r"<script(?:\s[^>]*)?>(.*?)</script>", page, flags=re.S)
    return [
        "'sha256-" + base64.b64encode(hashlib.sha256(b.encode("utf-8")).digest()).decode() + "'"
        for b in [*bodies, *extra]
    ]


def content_security_policy(script_sources: list[str], connect: str = "data:") -> str:
    """The page's Content-Security-Policy: scripts only those listed (no inline handlers,
    no other inline script), no network but ``connect``; meshcat's control panel needs
    inline styles and its embedded scene is fetched from ``data:`` URLs."""
    return (
        "default-src 'none'; script-src "
        + " ".join(script_sources)
        + f"; connect-src {connect}; img-src data: blob:; style-src 'unsafe-inline'; "
        "font-src data:; worker-src blob:; base-uri 'none'; form-action 'none'"
    )


def page_with_script(
    page: str, result: Result, scene: Scene, script_sources: tuple[str, ...] = (), connect: str = "data:"
) -> tuple[str, str]:
    """The viewer page with ffplanner's legend and script added, and its CSP.

    The hashes cover the viewer page's own scripts (meshcat's library and scene commands,
    whose data are base64) and ffplanner's script, taken before the legend (the only place
    with text from the run) goes in. Returns ``(page, csp)``.
    """
    from ffplanner.run.runfolder import PAGE_TAG

    script = _PAGE_SCRIPT % {"view": script_json(camera_view(scene))}
    csp = content_security_policy([*script_sources, *_script_hashes(page, script)], connect)
    page = page.replace("<title>MeshCat</title>", "<title>ffplanner playback</title>", 1)
    head = f'<meta charset=utf-8>{PAGE_TAG}<meta http-equiv="Content-Security-Policy" content="{csp}">'
    page = page.replace("<meta charset=utf-8>", head, 1)
    extra = _PAGE_LEGEND % {"title": _title(result)} + f"<script>{script}</script>\n"
    i = page.rfind("</body>")
    return page[:i] + extra + page[i:], csp


def playback_html(result: Result, mesh_dirs: Iterable[str | Path] = ()) -> str:
    """The self-contained playback page of ``result`` (HTML text); ``mesh_dirs``: see
    :func:`build_scene`."""
    vis = offline_visualizer()
    scene = build_scene(vis, result, mesh_dirs)
    return page_with_script(vis.static_html(), result, scene)[0]


def write_playback_html(path: Path, result: Result, mesh_dirs: Iterable[str | Path] = ()) -> Path:
    """Write the self-contained meshcat playback page of ``result`` to ``path``.

    The page embeds meshcat's viewer and the whole scene (no network needed); it plays
    the motion over the whole horizon; ``path#t=SECONDS`` opens it paused at a time.
    Written atomically (temporary file, then rename).
    """
    path = Path(path)
    html = playback_html(result, mesh_dirs)
    from ffplanner.run.result import atomic_file

    with atomic_file(path) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path
