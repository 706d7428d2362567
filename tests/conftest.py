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


#: The tiny scene's reference pose (display units) and the offset of the pose that gradients
#: are taken at, as in ``tools/check_gradients.py``.
TINY_REFERENCE = {"pelvis_vertical": 1.0, "somersault": 10.0, "l_arm_abduction": 60.0,
                  "r_arm_abduction": 30.0, "r_thigh_elevation": 20.0}  # fmt: skip
TINY_OFFSET = {"pelvis_vertical": 0.02, "pelvis_ap": -0.015, "somersault": 4.0, "twist": 5.0,
               "l_arm_abduction": 6.0, "r_thigh_elevation": -5.0}  # fmt: skip


@pytest.fixture(scope="session")
def tiny_objective(mi):
    """Factory ``(region="full", ad_integrator="direct_projective", edge_spp=0) -> (objective, q)``.

    The target is the tracking body rendered at :data:`TINY_REFERENCE` on the tiny test scene
    (256 spp, seed 99, with ``ad_integrator``); ``q`` is that pose moved by :data:`TINY_OFFSET`
    (metres, degrees). The objective renders at 32 spp.
    """
    import math

    from mitrack.body.model import default_body_path, load_body
    from mitrack.io.toml import scenes_dir
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene, load_scene
    from mitrack.score.difference import ScoreSettings
    from mitrack.score.objective import Objective

    def build(region="full", ad_integrator="direct_projective", edge_spp=0):
        spec = load_scene(scenes_dir() / "tiny-test.toml").with_render(ad_integrator=ad_integrator, edge_spp=edge_spp)
        body = load_body(default_body_path())
        V = body.variables
        scene = Scene(spec, body)
        q_ref = V.pack(TINY_REFERENCE, display=True)
        scene.set_pose(q_ref)
        r = Renderer(scene)
        targets = [r.image(c, spp=256, seed=99, integrator=ad_integrator) for c in range(len(scene.cameras))]
        q = q_ref.copy()
        for name, d in TINY_OFFSET.items():
            q[V.index[name]] += d if V[name].kind == "translation" else math.radians(d)
        return Objective(scene, targets, ScoreSettings(region=region), spp=32, renderer=r), q

    return build


@pytest.fixture(scope="session")
def tiny_fd_steps():
    """Central finite-difference steps by variable kind for :func:`tiny_objective`: 2 mm, 1 deg."""
    import math

    return {"translation": 2e-3, "orientation": math.radians(1.0), "joint": math.radians(1.0)}
