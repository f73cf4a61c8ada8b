"""sph_ref: the readable NumPy reference of the 2D delta-SPH solver (Marrone et al.).

Every equation of the paper lives here once, vectorised NumPy, with its number in
the docstring. ``sph_fast`` replaces the hot functions with numba twins.
"""
from . import (boundary, free_surface, geometry, integrate, kernel, neighbors,  # noqa: F401
               operators, scheme, state)

__all__ = ["boundary", "free_surface", "geometry", "integrate", "kernel", "neighbors",
           "operators", "scheme", "state"]
__version__ = "0.1.0"
