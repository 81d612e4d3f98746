"""Shared pytest configuration.

Hypothesis runs derandomised (a fixed seed, no example database) so that CI is reproducible;
set ``HYPOTHESIS_PROFILE=dev`` locally for fresh random examples.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
