"""``vfs view``: a browser dashboard of a rig run that needs nothing installed.

- live: the page connects to a run's Foxglove WebSocket stream (``vfs replay --live``,
  :mod:`rig_bridge.watch.live`) and plots it as it comes;
- review: ``vfs view run.mcap`` reads the log (:class:`Review`, :func:`review_data`) and the page
  shows loops per cycle, the first cycle against the later ones, the twin's error per cycle, the
  time series (zoomable: ``/window.json?t0=&t1=``, level of detail) and the events; a long log
  is previewed first while it is read.

The page is this package's own small HTML and JavaScript (``static/``: no framework, no CDN,
nothing fetched from outside); :class:`ViewServer` serves it with the standard library's
``http.server`` on 127.0.0.1 unless the user names another address.
"""

from __future__ import annotations

import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

from ...errors import RigError
from .review import Review, review_data

DEFAULT_VIEW_PORT = 8766
#: the page's files (package data) and their media types
STATIC = {"/": ("index.html", "text/html; charset=utf-8"),
          "/index.html": ("index.html", "text/html; charset=utf-8"),
          "/plot.js": ("plot.js", "text/javascript; charset=utf-8"),
          "/dashboard.js": ("dashboard.js", "text/javascript; charset=utf-8"),
          "/style.css": ("style.css", "text/css; charset=utf-8")}


def static_file(name: str) -> bytes:
    """A file of the page (``static/NAME``)."""
    return resources.files(__name__).joinpath("static", name).read_bytes()


class ViewServer:
    """Serves the dashboard on ``host:port`` (port 0: any free one) in a thread. ``config``
    is what the page reads first (``/config.json``: ``{"mode": "live", "ws": URL}`` or
    ``{"mode": "review"}``); ``data`` the review's ``/data.json``. A port in use is a one-line
    :class:`RigError`."""

    def __init__(self, config: dict[str, Any], data: dict[str, Any] | Review | None = None,
                 host: str = "127.0.0.1", port: int = DEFAULT_VIEW_PORT) -> None:
        files = {path: (static_file(name), media) for path, (name, media) in STATIC.items()}
        files["/config.json"] = (json.dumps(config).encode(), "application/json")
        review = data if isinstance(data, Review) else None
        if isinstance(data, dict):
            files["/data.json"] = (json.dumps(data, allow_nan=False).encode(), "application/json")

        def window(query: str) -> tuple[HTTPStatus, bytes]:
            """``/window.json?t0=&t1=`` [s]: the zoom (503 while the log is being read)."""
            from urllib.parse import parse_qs

            q = parse_qs(query)
            try:
                t0, t1 = float(q["t0"][0]), float(q["t1"][0])
                w = review.window(t0, t1) if review is not None else None
            except (KeyError, ValueError) as exc:
                return HTTPStatus.BAD_REQUEST, json.dumps({"error": str(exc)}).encode()
            if w is None:
                return HTTPStatus.SERVICE_UNAVAILABLE, b'{"error": "the log is being read"}'
            return HTTPStatus.OK, json.dumps(w, allow_nan=False).encode()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                path, _, query = self.path.partition("?")
                status = HTTPStatus.OK
                if review is not None and path == "/data.json":
                    body, media = review.data(), "application/json"
                elif review is not None and path == "/window.json":
                    (status, body), media = window(query), "application/json"
                elif path in files:
                    body, media = files[path]
                else:
                    self.send_error(HTTPStatus.NOT_FOUND)
                    return
                self.send_response(status)
                self.send_header("Content-Type", media)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
                return  # quiet: the command prints its one line

        if not 0 <= port <= 65535:
            raise RigError(f"--port: must be 0 to 65535, got {port}")
        try:
            self._httpd = ThreadingHTTPServer((host, port), Handler)
        except OSError as exc:
            raise RigError(f"vfs view: cannot serve on {host}:{port}: {exc.strerror or exc}"
                           " (another vfs view running? choose --port)") from None
        self._httpd.daemon_threads = True
        self.host = host
        self.port = int(self._httpd.server_address[1])
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="vfs-view",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> ViewServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["DEFAULT_VIEW_PORT", "Review", "ViewServer", "review_data", "static_file"]
