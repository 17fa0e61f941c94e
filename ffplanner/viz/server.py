"""The live playback server of ``ffplanner view``: meshcat's viewer on tornado, bound to
localhost, checking the Host header and the websocket origin."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from ffplanner.errors import FFPlannerError
from ffplanner.run.result import Result

if TYPE_CHECKING:  # imported lazily at run time (see above)
    import asyncio

    import tornado.httpserver

from ffplanner.viz.page import OfflineWindow, page_with_script
from ffplanner.viz.scene import build_scene, meshcat_server

_log = logging.getLogger(__name__)

DEFAULT_PORT = 7000


# --------------------------------------------------------------------------- live server
class PlaybackServer:
    """Serve the scene of ``result`` to meshcat's live viewer over HTTP + websocket.

    The page is meshcat's own viewer (``/static/``); on connection the websocket sends
    the recorded scene, as a meshcat server does. Runs its event loop in a thread;
    ``close()`` stops it and releases the port. Binds ``host`` (default 127.0.0.1).

    Args:
        result: the run to show.
        host: address to bind.
        port: TCP port; ``None`` picks the first free one from 7000.

    Raises (from :meth:`start`):
        FFPlannerError: the port is in use (or no free port was found).
    """

    def __init__(
        self,
        result: Result,
        host: str = "127.0.0.1",
        port: int | None = None,
        mesh_dirs: Iterable[str | Path] = (),
    ) -> None:
        self.result = result
        self.host = host
        self.port = port
        self._window = OfflineWindow()
        meshcat_server()
        import meshcat

        scene = build_scene(meshcat.Visualizer(window=self._window), result, mesh_dirs)
        self._messages = self._window.messages()
        zs = meshcat_server()
        index = Path(zs.VIEWER_ROOT, zs.VIEWER_HTML).read_text(encoding="utf-8")
        # served with its CSP as a header too (a header also covers the static files);
        # the page loads meshcat's library from this server
        page, csp = page_with_script(index, result, scene, ("'self'",), connect="'self'")
        self._index = page.encode("utf-8")
        self._csp = csp
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: tornado.httpserver.HTTPServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("", "0.0.0.0") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/static/"

    def _make_app(self):
        import tornado.web
        import tornado.websocket

        zs = meshcat_server()

        messages, index, csp = self._messages, self._index, self._csp
        allowed = self.allowed_host

        def guard(handler) -> None:
            """Refuse a request whose Host header names another host (DNS rebinding: a
            web page of another site that resolves its name to this machine)."""
            if not allowed(handler.request.host):
                raise tornado.web.HTTPError(403, reason="unexpected Host header")
            handler.set_header("Content-Security-Policy", csp + "; frame-ancestors 'none'")
            handler.set_header("X-Content-Type-Options", "nosniff")

        class Index(tornado.web.RequestHandler):
            def prepare(self) -> None:
                guard(self)

            def get(self, _name=None) -> None:
                self.set_header("Content-Type", "text/html; charset=utf-8")
                self.set_header("Cache-Control", "no-store")
                self.write(index)

        class Static(zs.StaticFileHandlerNoCache):
            def prepare(self) -> None:
                guard(self)

        class SceneSocket(tornado.websocket.WebSocketHandler):
            def prepare(self) -> None:
                if not allowed(self.request.host):
                    raise tornado.web.HTTPError(403, reason="unexpected Host header")

            def check_origin(self, origin: str) -> bool:
                """Only the viewer page this server serves may connect (another site's
                page in the same browser may not)."""
                import urllib.parse

                u = urllib.parse.urlsplit(origin)
                return u.scheme == "http" and bool(u.netloc) and allowed(u.netloc)

            def open(self) -> None:
                for m in messages:
                    self.write_message(m, binary=True)

            def on_message(self, message) -> None:  # the viewer sends images only on request
                pass

        return tornado.web.Application(
            [
                (r"/static/(index\.html)?", Index),
                (r"/static/(.*)", Static, {"path": zs.VIEWER_ROOT}),
                (r"/", SceneSocket),
            ]
        )

    def allowed_host(self, netloc: str) -> bool:
        """Whether a Host header (or an Origin's ``host:port``) names this server: the port
        it listens on and, as host, the one it was bound to, ``127.0.0.1``, ``localhost``,
        ``[::1]``, or — when bound to all interfaces — any IP address (never a DNS name
        other than ``localhost``)."""
        import ipaddress

        host, sep, port = netloc.rpartition(":")
        if not sep or not port.isdigit() or int(port) != self.port:
            return False
        host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
        host = host.lower()
        bound = self.host.lower().strip("[]")
        if host in ("127.0.0.1", "localhost", "::1", bound):
            return True
        if bound in ("", "0.0.0.0", "::"):
            try:
                ipaddress.ip_address(host)
            except ValueError:
                return False
            return True
        return False

    def start(self) -> PlaybackServer:
        """Bind and serve in a background thread; returns once listening."""
        import asyncio

        import tornado.httpserver

        ready = threading.Event()
        failure: list[BaseException] = []

        def bind(server) -> None:
            if self.port is not None:
                try:
                    server.listen(self.port, address=self.host)
                except OSError as exc:
                    raise FFPlannerError(
                        f"cannot serve on {self.host}:{self.port}: {exc.strerror or exc} (the port is "
                        "in use by another program or another 'ffplanner view'; pick another with "
                        "--port P, or leave --port out to take the first free port from "
                        f"{DEFAULT_PORT})"
                    ) from None
                return
            for port in range(DEFAULT_PORT, DEFAULT_PORT + 100):
                try:
                    server.listen(port, address=self.host)
                except OSError:
                    continue
                self.port = port
                return
            raise FFPlannerError(
                f"no free port on {self.host} in {DEFAULT_PORT}..{DEFAULT_PORT + 99}; pick one with --port P"
            )

        def run() -> None:
            loop = asyncio.new_event_loop()
            asyncio.set_event_loop(loop)
            try:
                server = tornado.httpserver.HTTPServer(self._make_app())
                bind(server)
            except BaseException as exc:
                failure.append(exc)
                loop.close()
                ready.set()
                return
            self._loop, self._server = loop, server
            ready.set()
            try:
                loop.run_forever()
            finally:
                server.stop()
                loop.run_until_complete(server.close_all_connections())
                loop.close()

        self._thread = threading.Thread(target=run, name="ffplanner-view", daemon=True)
        self._thread.start()
        ready.wait()
        if failure:
            self._thread.join()
            raise failure[0]
        _log.info("serving %s", self.url)
        return self

    def close(self) -> None:
        """Stop serving and release the port (idempotent)."""
        if self._loop is not None and self._thread is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=10)
        self._loop = None

    def __enter__(self) -> PlaybackServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
