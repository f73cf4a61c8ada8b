"""sph2d: the program around the two backends.

Scenes (``scene``, ``scenes/*.toml``), the driver (``run``), output, figures,
analysis, speed/accuracy studies (``study``), benchmarks (``bench``) and the ``sph``
command (``cli``). It calls a backend object (``sph_ref.backend.BACKEND`` or
``sph_fast.backend.BACKEND``) and never knows which. Imports run one way:
sph2d -> sph_fast -> sph_ref.
"""
import importlib

__all__ = ["analysis", "bench", "cli", "figures", "output", "run", "scene", "study"]
__version__ = "0.1.0"


def __getattr__(name):
    # submodules on first use, so that ``import sph2d; sph2d.scene.load(...)`` works
    # without importing numba or matplotlib up front
    if name in __all__:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
