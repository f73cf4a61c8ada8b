"""Shared pytest/hypothesis configuration.

Profiles: ``ci`` (default under CI=true, few examples so the suite stays fast on
2 cores) and ``dev`` (more examples, for local exploration). Select one with
``HYPOTHESIS_PROFILE=dev``. Deadlines are off: numba compiles on first call.
"""
import os

import matplotlib
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

settings.register_profile(
    "ci", max_examples=25, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "dev", max_examples=200, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
