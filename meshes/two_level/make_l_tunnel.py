"""Regenerate ``l_tunnel.stl``: an L-shaped covered channel (a tunnel with a bend).

The channel is 0.02 m wide and 0.02 m high, roofed with 4 mm plates; it runs along +x, then turns
along +y, open at both ends. Run from this folder: ``python make_l_tunnel.py``.
"""

from polyroute.primitives import box_between, union

CLEAR_HEIGHT_M, WALL_M, WIDTH_M = 0.02, 0.004, 0.02

h, t, w = CLEAR_HEIGHT_M, WALL_M, WIDTH_M
parts = [
    box_between([-0.03, -w / 2 - t, 0], [0.03 + w / 2 + t, -w / 2, h]),  # outer wall, x leg
    box_between([0.03 + w / 2, -w / 2, 0], [0.03 + w / 2 + t, 0.05, h]),  # outer wall, y leg
    box_between([-0.03, w / 2, 0], [0.03 - w / 2, w / 2 + t, h]),  # inner wall, x leg
    box_between([0.03 - w / 2 - t, w / 2, 0], [0.03 - w / 2, 0.05, h]),  # inner wall, y leg
    box_between([-0.03, -w / 2 - t, h], [0.03 + w / 2 + t, w / 2 + t, h + t]),  # roof, x leg
    box_between([0.03 - w / 2 - t, w / 2, h], [0.03 + w / 2 + t, 0.05, h + t]),  # roof, y leg
]
union(parts).export("l_tunnel.stl")
