"""Where the viewer's commands go live: a local web server, or an existing meshcat-server.

Neither uses meshcat's ``ViewerWindow`` / ``ZMQWebSocketBridge`` (class-level zmq contexts,
prints, a file server listening on every interface). :class:`LocalServer` serves meshcat's
viewer files and a websocket from a tornado loop in a daemon thread, bound to ``127.0.0.1``
only. :class:`ZmqClient` talks to a meshcat-server the user started, with its own zmq context.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from polyroute.viz.errors import ViewerError

#: Host every server of this package listens on.
LOCALHOST = "127.0.0.1"


class LocalServer:
    """meshcat's web viewer served on ``http://127.0.0.1:PORT/static/`` with a websocket.

    A browser that connects receives every command recorded so far (``replay``), then every
    new command as it is sent.

    Raises:
        ViewerError: the port is in use or cannot be bound.
    """

    def __init__(self, viewer_root: Path, replay: Callable[[], list[bytes]], *, port: int) -> None:
        import tornado.httpserver
        import tornado.netutil
        import tornado.web
        import tornado.websocket

        try:
            self._sockets = tornado.netutil.bind_sockets(port, address=LOCALHOST)
        except OSError as exc:
            raise ViewerError(
                f"cannot listen on {LOCALHOST}:{port}: {exc.strerror or exc}; the port is "
                f"probably in use (another viewer?): pass another port, or port 0 for any free one"
            ) from exc
        self.port = int(self._sockets[0].getsockname()[1])
        self._clients: set[Any] = set()
        clients = self._clients

        class _Socket(tornado.websocket.WebSocketHandler):
            def open(self) -> None:  # noqa: D102 - tornado hook
                clients.add(self)
                for data in replay():
                    self.write_message(data, binary=True)

            def on_message(self, message: str | bytes) -> None:  # noqa: D102 - tornado hook
                return None

            def on_close(self) -> None:  # noqa: D102 - tornado hook
                clients.discard(self)

        class _Static(tornado.web.StaticFileHandler):
            def set_extra_headers(self, path: str) -> None:  # noqa: D102 - tornado hook
                self.set_header("Cache-Control", "no-store, max-age=0")

        app = tornado.web.Application(
            [
                (
                    r"/static/(.*)",
                    _Static,
                    {"path": str(viewer_root), "default_filename": "index.html"},
                ),
                (r"/", _Socket),
            ],
            log_function=lambda handler: None,  # tornado would log every request on stderr
        )
        self._loop: asyncio.AbstractEventLoop | None = None
        ready = threading.Event()

        def run() -> None:
            loop = asyncio.new_event_loop()
            asyncio.set_event_loop(loop)
            self._loop = loop
            server = tornado.httpserver.HTTPServer(app)
            server.add_sockets(self._sockets)
            ready.set()
            try:
                loop.run_forever()
            finally:
                server.stop()
                loop.run_until_complete(loop.shutdown_asyncgens())
                loop.close()

        self._thread = threading.Thread(
            target=run, name=f"polyroute-viewer-{self.port}", daemon=True
        )
        self._thread.start()
        ready.wait()

    @property
    def url(self) -> str:
        """Address of the viewer page."""
        return f"http://{LOCALHOST}:{self.port}/static/"

    def send(self, data: bytes) -> None:
        """Forward one packed command to every connected browser."""
        if self._loop is None or self._loop.is_closed():
            return
        self._loop.call_soon_threadsafe(self._broadcast, data)

    def _broadcast(self, data: bytes) -> None:
        for client in list(self._clients):
            client.write_message(data, binary=True)

    def close(self) -> None:
        """Stop the server thread and release the port."""
        if self._loop is not None and not self._loop.is_closed():
            for client in list(self._clients):
                self._loop.call_soon_threadsafe(client.close)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)
        for sock in self._sockets:
            sock.close()


class ZmqClient:
    """Sends commands to a meshcat-server over zmq, with a context of its own.

    Raises:
        ViewerError: nothing answers at ``zmq_url`` within ``timeout_s``.
    """

    def __init__(self, zmq_url: str, *, timeout_s: float = 5.0) -> None:
        import zmq

        self._zmq = zmq
        self.zmq_url = zmq_url
        self._timeout_ms = int(timeout_s * 1000)
        self._context = zmq.Context()
        self._socket = self._connect()
        self.url = self._request([b"url"]).decode("utf-8")
        # meshcat-server's receiver needs a fresh connection after the url request
        self._socket.close()
        self._socket = self._connect()

    def _connect(self) -> Any:
        sock = self._context.socket(self._zmq.REQ)
        sock.setsockopt(self._zmq.RCVTIMEO, self._timeout_ms)
        sock.setsockopt(self._zmq.SNDTIMEO, self._timeout_ms)
        sock.setsockopt(self._zmq.LINGER, 0)
        sock.connect(self.zmq_url)
        return sock

    def _request(self, frames: list[bytes]) -> bytes:
        try:
            self._socket.send_multipart(frames)
            return self._socket.recv()
        except self._zmq.error.Again as exc:
            self._socket.close()
            self._socket = self._connect()
            raise ViewerError(
                f"no meshcat-server answered at {self.zmq_url} within "
                f"{self._timeout_ms / 1000:.1f} s; start one with `meshcat-server` and pass the "
                f"zmq_url it prints, or let the viewer serve itself (no zmq_url)"
            ) from exc

    def send(self, command_type: str, path: str, data: bytes) -> None:
        """Send one packed command."""
        self._request([command_type.encode("utf-8"), path.encode("utf-8"), data])

    def close(self) -> None:
        """Close the socket and the context."""
        self._socket.close()
        self._context.term()
