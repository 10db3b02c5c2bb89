"""The one meshcat wrapper: :class:`SceneViewer`.

A viewer records every command (meshcat's own scene-tree semantics: ``set_object`` replaces an
object and its properties, later transforms replace earlier ones) under one scene root, and
forwards each command to a live backend when it has one:

- ``SceneViewer()`` is headless: nothing listens, nothing prints; :meth:`SceneViewer.save_html`
  and :meth:`SceneViewer.static_html` still work (tests, ``polyroute demo``).
- ``SceneViewer(serve=True, port=7000)`` serves meshcat's viewer on ``http://127.0.0.1:PORT``
  from a thread (127.0.0.1 only).
- ``SceneViewer(zmq_url="tcp://127.0.0.1:6000")`` drives a meshcat-server started elsewhere.

meshcat is imported only here and in the layer modules, through
:func:`polyroute.backends.import_meshcat`; only its pure data classes (geometry, commands,
animation) are used, never its ``Visualizer``, which holds class-level zmq contexts and prints.
"""

from __future__ import annotations

import base64
import json
import os
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from polyroute.atomic_write import write_atomic
from polyroute.backends import import_meshcat
from polyroute.viz.errors import ViewerError

#: Name of the scene root every layer lives under (``/polyroute/board``, ...).
DEFAULT_ROOT = "polyroute"
_UUID_NAMESPACE = uuid.UUID("5b0e4d52-63a4-4c4f-9a51-2f6a1d6c7e10")


class _Node:
    __slots__ = ("animation", "children", "object", "properties", "transform")

    def __init__(self) -> None:
        self.object: bytes | None = None
        self.transform: bytes | None = None
        self.properties: dict[str, bytes] = {}
        self.children: dict[str, _Node] = {}

    def find(self, parts: list[str]) -> _Node:
        node = self
        for part in parts:
            node = node.children.setdefault(part, _Node())
        return node

    def walk(self) -> Iterator[_Node]:
        yield self
        for child in self.children.values():
            yield from child.walk()


class SceneViewer:
    """One meshcat scene under one root path, live or headless.

    Args:
        root: name of the scene root; every relative path is placed under ``/root``.
        serve: serve the viewer on ``127.0.0.1:port`` from a background thread.
        port: port of the served viewer (0: any free port).
        zmq_url: drive an existing meshcat-server instead (``tcp://127.0.0.1:6000``).

    Raises:
        ViewerError: the port is in use, or no meshcat-server answers at ``zmq_url``.
    """

    def __init__(
        self,
        *,
        root: str = DEFAULT_ROOT,
        serve: bool = False,
        port: int = 7000,
        zmq_url: str | None = None,
    ) -> None:
        if not root or "/" in root:
            raise ViewerError(f"the scene root must be one non-empty path element, got {root!r}")
        if serve and zmq_url is not None:
            raise ViewerError("pass either serve=True or zmq_url, not both")
        with warnings.catch_warnings():  # meshcat's server module imports a deprecated zmq API
            warnings.simplefilter("ignore", DeprecationWarning)
            self._mc = import_meshcat()
        import umsgpack  # meshcat's msgpack dependency

        self._pack = umsgpack.packb
        self.root = root
        self._tree = _Node()
        self._animation: bytes | None = None
        self._layers: list[str] = []
        self._server: Any = None
        self._zmq: Any = None
        if serve:
            from polyroute.viz.server import LocalServer

            self._server = LocalServer(self.viewer_assets / "dist", self._replay, port=port)
        elif zmq_url is not None:
            from polyroute.viz.server import ZmqClient

            self._zmq = ZmqClient(zmq_url)

    # ------------------------------------------------------------------ basics
    @property
    def meshcat(self) -> ModuleType:
        """The meshcat package (for its geometry and material classes)."""
        return self._mc

    @property
    def viewer_assets(self) -> Path:
        """The bundled meshcat web viewer folder (``dist/main.min.js``, ``dist/index.html``)."""
        return Path(self._mc.__file__).resolve().parent / "viewer"

    @property
    def is_live(self) -> bool:
        """A browser can watch this viewer (it serves or drives a meshcat-server)."""
        return self._server is not None or self._zmq is not None

    def url(self) -> str:
        """Address of the live viewer page.

        Raises:
            ViewerError: the viewer is headless.
        """
        if self._server is not None:
            return str(self._server.url)
        if self._zmq is not None:
            return str(self._zmq.url)
        raise ViewerError("a headless viewer has no URL; build it with serve=True or zmq_url")

    def close(self) -> None:
        """Stop the server or disconnect (a headless viewer has nothing to close)."""
        if self._server is not None:
            self._server.close()
            self._server = None
        if self._zmq is not None:
            self._zmq.close()
            self._zmq = None

    def __enter__(self) -> SceneViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def path(self, relative: str) -> str:
        """Absolute scene path of ``relative`` (already absolute paths start with ``/``)."""
        if relative.startswith("/"):
            return relative
        return f"/{self.root}/{relative}".rstrip("/")

    @property
    def layers(self) -> tuple[str, ...]:
        """The layers added so far, as paths relative to the root."""
        return tuple(self._layers)

    def register_layer(self, name: str) -> None:
        """Record that layer ``name`` (a path under the root) exists."""
        if name not in self._layers:
            self._layers.append(name)

    # ---------------------------------------------------------------- commands
    def set_object(self, path: str, geometry: Any, material: Any | None = None) -> None:
        """Place ``geometry`` (with ``material``) or a meshcat object at ``path``.

        The uuids meshcat draws from ``uuid1`` (host MAC address and clock) are replaced by
        ones derived from the path, so the exported HTML is reproducible and anonymous.
        """
        g = self._mc.geometry
        full = self.path(path)
        if isinstance(geometry, g.Object):
            obj = geometry
        elif isinstance(material, g.PointsMaterial):
            obj = g.Points(geometry, material)
        else:
            obj = g.Mesh(geometry, material if material is not None else g.MeshPhongMaterial())
        obj.uuid = str(uuid.uuid5(_UUID_NAMESPACE, full + "#object"))
        obj.geometry.uuid = str(uuid.uuid5(_UUID_NAMESPACE, full + "#geometry"))
        obj.material.uuid = str(uuid.uuid5(_UUID_NAMESPACE, full + "#material"))
        command = {"type": "set_object", "object": obj.lower(), "path": full}
        node = self._tree.find(_split(full))
        node.object = self._send(command)
        node.properties = {}

    def set_transform(self, path: str, T: np.ndarray) -> None:
        """Set the 4x4 pose of the node at ``path`` relative to its parent."""
        matrix = np.asarray(T, dtype=float)
        if matrix.shape != (4, 4):
            raise ViewerError(f"a transform must be 4x4, got shape {matrix.shape}")
        full = self.path(path)
        command = {"type": "set_transform", "path": full, "matrix": matrix.T.flatten().tolist()}
        self._tree.find(_split(full)).transform = self._send(command)

    def set_property(self, path: str, key: str, value: Any) -> None:
        """Set a three.js property (``visible``, ``position``, ``color``, ...) at ``path``."""
        full = self.path(path)
        command = {"type": "set_property", "path": full, "property": key, "value": value}
        self._tree.find(_split(full)).properties[key] = self._send(command)

    def set_visible(self, path: str, visible: bool) -> None:
        """Show or hide the node at ``path`` (its checkbox in the viewer's controls follows)."""
        self.set_property(path, "visible", bool(visible))

    def set_animation(self, animation: Any, *, play: bool = False, repetitions: int = 1) -> None:
        """Load a meshcat ``Animation`` (replacing any earlier one)."""
        command = self._mc.commands.SetAnimation(animation, play=play, repetitions=repetitions)
        self._animation = self._send(command.lower())

    def delete(self, path: str) -> None:
        """Remove the node at ``path`` and everything under it."""
        full = self.path(path)
        parts = _split(full)
        if not parts:
            raise ViewerError("refusing to delete the whole scene")
        parent = self._tree.find(parts[:-1])
        parent.children.pop(parts[-1], None)
        self._send({"type": "delete", "path": full})

    def commands(self) -> list[bytes]:
        """Every recorded command, packed with msgpack, in the order a browser must apply them."""
        return self._replay()

    def _replay(self) -> list[bytes]:
        packed: list[bytes] = []
        for node in self._tree.walk():
            if node.object is not None:
                packed.append(node.object)
            packed.extend(node.properties.values())
            if node.transform is not None:
                packed.append(node.transform)
        if self._animation is not None:
            packed.append(self._animation)
        return packed

    def _send(self, command: dict[str, Any]) -> bytes:
        data = self._pack(command)
        if self._server is not None:
            self._server.send(data)
        elif self._zmq is not None:
            self._zmq.send(command["type"], command["path"], data)
        return data

    # ------------------------------------------------------------ static HTML
    def static_html(self, *, title: str = "polyroute") -> str:
        """The whole scene as one self-contained HTML page (viewer JS inlined, works offline).

        The commands are embedded as base64 msgpack blobs and applied in order, synchronously
        (meshcat's own export uses one ``fetch`` per command, whose order is not guaranteed).
        """
        script = (self.viewer_assets / "dist" / "main.min.js").read_text(encoding="utf-8")
        blobs = [base64.b64encode(c).decode("ascii") for c in self._replay()]
        manifest = {"root": f"/{self.root}", "layers": [self.path(n) for n in self._layers]}
        return _HTML_TEMPLATE.format(
            title=_escape(title),
            script=script.replace("</script", "<\\/script"),
            commands=json.dumps(blobs),
            manifest=json.dumps(manifest),
        )

    def save_html(self, path: str | os.PathLike[str], *, title: str = "polyroute") -> Path:
        """Write :meth:`static_html` to ``path`` atomically (temp file in the folder, rename).

        Raises:
            ViewerError: the folder does not exist or cannot be written.
        """
        target = Path(path)
        html = self.static_html(title=title)
        return write_atomic(target, html, error=ViewerError)


def _split(path: str) -> list[str]:
    return [p for p in path.split("/") if p]


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_HTML_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script type="application/json" id="polyroute-manifest">{manifest}</script>
<script type="application/json" id="polyroute-commands">{commands}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var blobs = JSON.parse(document.getElementById("polyroute-commands").textContent);
  for (var i = 0; i < blobs.length; i++) {{
    var text = atob(blobs[i]);
    var bytes = new Uint8Array(text.length);
    for (var k = 0; k < text.length; k++) {{ bytes[k] = text.charCodeAt(k); }}
    viewer.handle_command_bytearray(bytes);
  }}
}})();
</script>
</body>
</html>
"""
