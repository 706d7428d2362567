"""The body's baked indirect light against a traced bounce (tiny scene)."""

import numpy as np
import pytest

from mitrack.body.model import default_body_path, load_body
from mitrack.io.toml import scenes_dir
from mitrack.render.indirect import bake_indirect
from mitrack.render.renderer import Renderer
from mitrack.render.scene import Scene, load_scene


@pytest.fixture(scope="module")
def posed(mi):
    body = load_body(default_body_path())
    scene = Scene(load_scene(scenes_dir() / "tiny-test.toml"), body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60, "twist": 30}, display=True))
    return scene


def _body_means(posed, renders):
    r = Renderer(posed)
    body = r.mask(0).astype(bool)
    assert body.sum() > 50
    return [r.image(0, spp=spp, seed=1, integrator=integ)[body].mean(0) for integ, spp in renders]


def _baked_means(posed, light):
    """Body-pixel mean of ``studio`` with ``light`` baked on (zeroed again after)."""
    posed.set_indirect(light)
    try:
        return _body_means(posed, [("studio", 16)])[0]
    finally:
        posed.set_indirect(None)


def test_baked_light_is_the_traced_bounce(posed):
    """Without ambient occlusion the bake is ``studio_indirect``'s bounce: on the body's
    pixels, ``studio`` with it is within a fifth of plain ``studio``'s difference."""
    light = bake_indirect(posed, samples=64, occlude_ambient=False)
    traced, plain = _body_means(posed, [("studio_indirect", 256), ("studio", 16)])
    baked = _baked_means(posed, light)
    missing = traced - plain  # the bounce that plain studio lacks, per channel
    assert missing.min() > 0.003  # there is light to bake
    assert np.abs(traced - baked).max() < missing.min() / 5
    np.testing.assert_array_equal(bake_indirect(posed, samples=64, occlude_ambient=False), light)  # seeded


def test_baked_light_with_ambient_occlusion_approaches_the_path_target(posed):
    """With ambient occlusion (the default) the body's pixels come within a third of the
    way from plain ``studio`` to the ``path`` render that synthesises targets."""
    light = bake_indirect(posed, samples=64)
    target, plain = _body_means(posed, [("path", 512), ("studio", 16)])
    baked = _baked_means(posed, light)
    assert np.abs(target - baked).max() < np.abs(target - plain).max() / 3


def test_zero_light_leaves_the_image_and_ad_twin_agrees(posed):
    """Zeroed baked light gives plain ``studio``'s image bit for bit, and with light the
    AD integrator's primal image stays the forward one."""
    r = Renderer(posed)
    plain = r.image(0, spp=4, seed=3, integrator="studio")
    posed.set_indirect(np.full((posed.mesh.n_vertices, 3), 0.05, np.float32))
    try:
        lit = r.image(0, spp=4, seed=3, integrator="studio")
        twin = r.image(0, spp=4, seed=3, integrator="studio_projective")
    finally:
        posed.set_indirect(None)
    assert lit.mean() > plain.mean() and np.array_equal(lit, twin)
    np.testing.assert_array_equal(r.image(0, spp=4, seed=3, integrator="studio"), plain)
    with pytest.raises(ValueError, match=r"set_indirect\(\): expected shape"):
        posed.set_indirect(np.zeros((3, 3)))
