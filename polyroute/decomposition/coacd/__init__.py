"""Geometry of the coacd backend (see :mod:`polyroute.decomposition.coacd_backend`).

``pieces``: free-space pieces as half-spaces intersected with a base solid, built from CoACD
hulls and cut by planes; ``refine``: the refinement rounds; ``cells``: the final merge;
``slivers``: thin cells merged or cut away; ``finish``: records, tunnel flags and the enforced
overlap and volume checks.
"""
