"""Kernels of the kinematic cable engine, compiled with numba, one module per piece of maths.

- :mod:`~.depth`: depth of points and segments in the inflated fixture pieces; the invariants;
- :mod:`~.contact`: placing a node at the nearest valid point within its rope's reach;
- :mod:`~.follow`: the drag (follow the leader behind the gripper) and the lay;
- :mod:`~.settle`: the drop to the supports, relaxation and respacing;
- :mod:`~.jit`: compiling and caching (one cache stamp for the whole package).

Everything is in the board frame (the board top is ``z = 0``), lengths in metres. The cable is
the rows of an ``(N, 3)`` node array with one rest length ``rest`` between neighbours;
``pinned[i]`` nodes never move. Fixture piece ``k`` is

- ``planes[k]``: rows ``[a, b, c, d, outer]``, ``a x + b y + c z + d <= 0`` inside, unit
  normals, *inflated* by the cable radius (a node centre outside keeps the cable surface outside
  the piece), padded with ``[0, 0, 0, -1, 0]``; the bottom plane of a piece standing on the board
  is left out (the board is there). ``outer`` is 1 for a face on the fixture's surface, 0 for one
  its neighbouring piece covers: a point is moved out through outer faces only;
- ``boxes[k]``: its inflated bounds ``(xmin, ymin, zmin, xmax, ymax, zmax)``;
- ``foot[k]``: rows ``[a, b, c]`` of its footprint seen from above, ``a x + b y + c <= 0``
  inside (not inflated), padded with ``[0, 0, -1]``;
- ``info[k] = (kind, top, mid, cx, cy)``: its kind (:data:`LOW`, :data:`DECK`, :data:`TALL`),
  its top and mid height and its footprint centre;

and ``grid = (x0, y0, 1 / cell, nx, ny)`` with ``index[index[c]:index[c + 1]]`` the pieces whose
inflated bounds overlap grid cell ``c`` (row-major; points off the grid meet no piece). The
geometry arguments ``planes, boxes, index, grid`` come in this order everywhere; ``tol`` is the
most a node or a segment may go into an inflated piece. Importing this package imports numba
and compiles the entry points (once per machine: later imports load them from the cache).
"""

from polyroute.sim.kinematic_kernels.contact import push_all
from polyroute.sim.kinematic_kernels.depth import (
    TRACE_COLUMNS,
    deepest,
    measure,
    path_entry,
)
from polyroute.sim.kinematic_kernels.follow import CAUGHT, DONE, HALTED, drag, lay
from polyroute.sim.kinematic_kernels.settle import DECK, LOW, TALL, settle

__all__ = [
    "CAUGHT",
    "DECK",
    "DONE",
    "HALTED",
    "LOW",
    "TALL",
    "TRACE_COLUMNS",
    "deepest",
    "drag",
    "lay",
    "measure",
    "path_entry",
    "push_all",
    "settle",
]
