"""Shared fixtures: the backend is initialised once, RNGs are seeded."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def mi():
    from mitrack.render import backend

    return backend.init()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
