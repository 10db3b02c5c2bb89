"""Visibility kernel compiled with numba: which cells a point sees past the fixtures.

A cell ``C`` is *seen* from a point ``p`` when the cone ``conv({p} U C)`` holds no fixture
material: for every fixture piece ``P`` the penetration depth of the cone and ``P`` is at most
``depth_m``. Two convex polytopes overlap by at most ``depth_m`` along a unit direction ``n``
when ``min(max_A n.x - min_B n.x, max_B n.x - min_A n.x) <= depth_m``, and their penetration
depth is the least such overlap over all directions; for polytopes it is reached at a facet
normal of either or at the cross product of an edge of each (the separating axis theorem,
with the touching allowed). The cone's vertices are ``p`` and the cell's; its facet normals are
among the cell's facet normals and the normals of the planes through ``p`` and a cell edge;
its edges among the cell's edges and the segments from ``p`` to each cell vertex. Testing a
superset of the candidates is exact. A point of the cone deeper than ``depth_m`` inside the
piece (on a segment from ``p`` to the cell's centroid or a vertex) proves the overlap at once.

Polytopes come padded: vertices ``(K, Vmax, 3)``, edges ``(K, Emax, 2)``, facet planes
``(K, Fmax, 4)`` (unit outward normals, ``n . x + d <= 0`` inside) with the real counts.
Imported by :mod:`polyroute.junctions` when a graph's junction table is first built.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.progress import announce_kernel_compile

announce_kernel_compile(__file__, "visibility")

_F1 = "float64[::1]"
_F2 = "float64[:, ::1]"
_F3 = "float64[:, :, ::1]"
_I1 = "int64[::1]"
_I3 = "int64[:, :, ::1]"
_POLY = f"{_F3}, {_I1}, {_I3}, {_I1}, {_F3}, {_I1}, {_F2}, {_F2}"
_SEEN_SIGNATURE = f"boolean[:, ::1]({_F2}, {_POLY}, {_POLY}, float64)"
_EPS = 1e-12


@njit(cache=True, nogil=True, inline="always")
def _overlap_along(nx, ny, nz, p, cv, nc, pv, npv):
    """Overlap of the cone (``p`` and ``cv[:nc]``) and a piece (``pv[:npv]``) along unit n."""
    a_lo = a_hi = nx * p[0] + ny * p[1] + nz * p[2]
    for i in range(nc):
        x = nx * cv[i, 0] + ny * cv[i, 1] + nz * cv[i, 2]
        a_lo = min(a_lo, x)
        a_hi = max(a_hi, x)
    b_lo = b_hi = nx * pv[0, 0] + ny * pv[0, 1] + nz * pv[0, 2]
    for i in range(1, npv):
        x = nx * pv[i, 0] + ny * pv[i, 1] + nz * pv[i, 2]
        b_lo = min(b_lo, x)
        b_hi = max(b_hi, x)
    return min(a_hi - b_lo, b_hi - a_lo)


@njit(cache=True, nogil=True, inline="always")
def _cross_overlap(ux, uy, uz, vx, vy, vz, p, cv, nc, pv, npv):
    """Overlap along ``u x v`` normalised; ``inf`` for (nearly) parallel ``u`` and ``v``."""
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    if norm <= _EPS * (np.sqrt(ux * ux + uy * uy + uz * uz) * np.sqrt(vx * vx + vy * vy + vz * vz)):
        return np.inf  # (a zero vector: p on a vertex)
    return _overlap_along(nx / norm, ny / norm, nz / norm, p, cv, nc, pv, npv)


@njit(cache=True, nogil=True, inline="always")
def _deep_on_segment(p, q, planes, nf, depth_m):
    """Some point of segment ``p q`` lies deeper than ``depth_m`` inside the planes' polytope."""
    s_lo, s_hi = 0.0, 1.0
    for f in range(nf):
        a = planes[f, 0] * p[0] + planes[f, 1] * p[1] + planes[f, 2] * p[2] + planes[f, 3]
        b = planes[f, 0] * q[0] + planes[f, 1] * q[1] + planes[f, 2] * q[2] + planes[f, 3]
        # value along the segment a + s (b - a) <= -depth_m
        a += depth_m
        b += depth_m
        if a > 0.0 and b > 0.0:
            return False
        if a > 0.0:
            s_lo = max(s_lo, a / (a - b))
        elif b > 0.0:
            s_hi = min(s_hi, a / (a - b))
    return s_hi - s_lo > 1e-9


@njit(cache=True, nogil=True)
def _cone_overlaps(
    p, k, c_v, c_nv, c_e, c_ne, c_f, c_nf, c_mid, k_v, k_nv, k_e, k_ne, k_f, k_nf, m, depth_m
):
    """The cone from ``p`` over cell ``k`` overlaps piece ``m`` by more than ``depth_m``."""
    cv, nc = c_v[k], c_nv[k]
    pv, npv = k_v[m], k_nv[m]
    # a witness first: the segment to the centroid or to a vertex, deep in the piece
    if _deep_on_segment(p, c_mid[k], k_f[m], k_nf[m], depth_m):
        return True
    for i in range(nc):
        if _deep_on_segment(p, cv[i], k_f[m], k_nf[m], depth_m):
            return True
    for f in range(k_nf[m]):
        pl = k_f[m, f]
        if _overlap_along(pl[0], pl[1], pl[2], p, cv, nc, pv, npv) <= depth_m:
            return False
    for f in range(c_nf[k]):
        pl = c_f[k, f]
        if _overlap_along(pl[0], pl[1], pl[2], p, cv, nc, pv, npv) <= depth_m:
            return False
    for e in range(c_ne[k]):  # planes through p and a cell edge
        a, b = cv[c_e[k, e, 0]], cv[c_e[k, e, 1]]
        ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        vx, vy, vz = a[0] - p[0], a[1] - p[1], a[2] - p[2]
        if _cross_overlap(ux, uy, uz, vx, vy, vz, p, cv, nc, pv, npv) <= depth_m:
            return False
    for e in range(k_ne[m]):  # planes through p and a piece edge (the shadow's sides)
        a, b = pv[k_e[m, e, 0]], pv[k_e[m, e, 1]]
        ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        vx, vy, vz = a[0] - p[0], a[1] - p[1], a[2] - p[2]
        if _cross_overlap(ux, uy, uz, vx, vy, vz, p, cv, nc, pv, npv) <= depth_m:
            return False
    for e in range(k_ne[m]):  # edge of the piece x edge of the cone
        a, b = pv[k_e[m, e, 0]], pv[k_e[m, e, 1]]
        ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        for g in range(c_ne[k]):
            c, d = cv[c_e[k, g, 0]], cv[c_e[k, g, 1]]
            vx, vy, vz = d[0] - c[0], d[1] - c[1], d[2] - c[2]
            if _cross_overlap(ux, uy, uz, vx, vy, vz, p, cv, nc, pv, npv) <= depth_m:
                return False
        for i in range(nc):
            vx, vy, vz = cv[i, 0] - p[0], cv[i, 1] - p[1], cv[i, 2] - p[2]
            if _cross_overlap(ux, uy, uz, vx, vy, vz, p, cv, nc, pv, npv) <= depth_m:
                return False
    return True


@njit(_SEEN_SIGNATURE, cache=True, nogil=True)
def seen_cells(
    centres, c_v, c_nv, c_e, c_ne, c_f, c_nf, c_lo, c_hi, k_v, k_nv, k_e, k_ne, k_f, k_nf, k_lo,
    k_hi, depth_m,
):  # fmt: skip
    """``seen[i, k]``: cell ``k`` is seen from ``centres[i]`` (its cone holds no fixture)."""
    n_cells, n_pieces = len(c_nv), len(k_nv)
    seen = np.ones((len(centres), n_cells), dtype=np.bool_)
    c_mid = np.zeros((n_cells, 3))
    for k in range(n_cells):
        for i in range(c_nv[k]):
            for j in range(3):
                c_mid[k, j] += c_v[k, i, j] / c_nv[k]
    for i in range(len(centres)):
        p = centres[i]
        for k in range(n_cells):
            for m in range(n_pieces):
                apart = False
                for j in range(3):  # the cone's box and the piece's box
                    lo, hi = min(p[j], c_lo[k, j]), max(p[j], c_hi[k, j])
                    if k_lo[m, j] >= hi - depth_m or k_hi[m, j] <= lo + depth_m:
                        apart = True
                        break
                if apart:
                    continue
                if _cone_overlaps(
                    p, k, c_v, c_nv, c_e, c_ne, c_f, c_nf, c_mid, k_v, k_nv, k_e, k_ne, k_f,
                    k_nf, m, depth_m,
                ):  # fmt: skip
                    seen[i, k] = False
                    break
    return seen
