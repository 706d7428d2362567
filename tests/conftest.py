"""Shared fixtures: the backend is initialised once, RNGs are seeded."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def load_tool():
    """``load_tool(name)``: the script ``tools/NAME.py`` loaded as a module (tools are not a package)."""
    import importlib.util
    from pathlib import Path

    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load


@pytest.fixture(scope="session")
def mi():
    from mitrack.render import backend

    return backend.init()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def tiny_objective(mi):
    """Factory ``(region="full", ad_integrator="direct_projective", edge_spp=0) -> (objective, q)``:
    :func:`mitrack.score.gradcheck.tiny_objective` (the tracking body at its reference pose on
    the tiny scene as the target; ``q`` that pose moved by its offset)."""
    from mitrack.score.gradcheck import tiny_objective

    return tiny_objective


@pytest.fixture(scope="session")
def tiny_fd_steps():
    """Central finite-difference steps by variable kind for :func:`tiny_objective`."""
    from mitrack.score.gradcheck import FD_STEPS

    return dict(FD_STEPS)
