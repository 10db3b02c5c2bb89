"""Geometry of the coacd backend (see :mod:`polyroute.decomposition.coacd_backend`).

``pieces``: free-space pieces as half-spaces intersected with a base solid, built from CoACD
hulls and refined by plane cuts. ``cells``: tunnel flags, tunnel-boundary cuts and the final merge.
"""
