"""Shared test settings: small thread pools so the suite behaves on 2 cores."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "2")
# busy-waiting OpenMP threads stall a loaded 2-core machine
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
