"""Real backgrounds: textured surfaces, and targets put into the rendered room by a plate.

The "real room" is the tiny test scene with a cluttered texture on its back wall and floor;
the modelled room is the plain tiny scene. A target rendered in the real room, put into
the rendered room through the real room's plate, must look like the model's render in the
modelled room: clutter gone, the body and its shadow kept.
"""

from __future__ import annotations

import numpy as np
import pytest

from mitrack.body.model import default_body_path, load_body
from mitrack.io.files import write_png
from mitrack.io.toml import scenes_dir
from mitrack.render.renderer import Renderer
from mitrack.render.scene import Scene
from mitrack.render.scene_file import load_scene
from mitrack.score.plate import body_mask, into_rendered_room


def _clutter(path, seed=3, size=(256, 128)):
    """An sRGB image of random coloured blocks: a cluttered wall."""
    rng = np.random.default_rng(seed)
    img = np.full((size[1], size[0], 3), 120, np.uint8)
    for _ in range(60):
        x, y = rng.integers(0, size[0]), rng.integers(0, size[1])
        w, h = rng.integers(8, 60), rng.integers(8, 40)
        img[y : y + h, x : x + w] = rng.integers(20, 250, 3)
    write_png(path, img)
    return path


@pytest.fixture(scope="module")
def rooms(tmp_path_factory):
    root = tmp_path_factory.mktemp("plate")
    tex = _clutter(root / "wall.png")
    text = (scenes_dir() / "tiny-test.toml").read_text()
    text = text.replace("colour = [0.18, 0.20, 0.24]", f'texture = "{tex.name}"')
    (root / "real.toml").write_text(text)
    real = load_scene(root / "real.toml")
    return real, load_scene(scenes_dir() / "tiny-test.toml")


def test_a_textured_wall_is_loaded_and_rendered(mi, rooms):
    real, plain = rooms
    wall = [s for s in real.surfaces if s.name == "back_wall"][0]
    assert wall.texture.endswith("wall.png")
    # the front camera sees the wall above row 50
    a = Renderer(Scene(real, None)).image(0, spp=16, seed=1, integrator="studio")[:50]
    plain_r = Renderer(Scene(plain, None))
    b, b2 = (plain_r.image(0, spp=16, seed=s, integrator="studio")[:50] for s in (1, 2))
    assert np.abs(a - b).mean() > 5 * np.abs(b2 - b).mean()  # the texture, far above the render noise


def test_bad_texture_is_an_error(tmp_path):
    from mitrack.io.toml import InputError

    text = (scenes_dir() / "tiny-test.toml").read_text()
    (tmp_path / "a.toml").write_text(text.replace("colour = [0.18, 0.20, 0.24]", 'texture = "none.png"'))
    with pytest.raises(InputError, match=r"a\.toml: environment\.wall\[0\]\.texture: .*none\.png: no such file"):
        load_scene(tmp_path / "a.toml")
    (tmp_path / "b.toml").write_text(text.replace("colour = [0.18, 0.20, 0.24]",
                                                  'colour = [0.18, 0.20, 0.24]\ntexture = "x.png"'))  # fmt: skip
    with pytest.raises(InputError, match=r"texture: give a colour or a texture, not both"):
        load_scene(tmp_path / "b.toml")


def test_the_formula_per_pixel():
    t = np.array([[[0.5, 0.4, 0.3], [0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [0.3, 0.3, 0.3]]], np.float32)
    p = np.array([[[0.2, 0.2, 0.2], [0.2, 0.2, 0.2], [0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]], np.float32)
    e = np.full_like(t, 0.6)
    mask = np.array([[True, False, False, False]])
    out = into_rendered_room(t, p, e, mask)
    np.testing.assert_allclose(out[0, 0], t[0, 0])  # the performer: the target itself
    np.testing.assert_allclose(out[0, 1], 0.3)  # a shadow halving the plate halves the rendered room
    np.testing.assert_allclose(out[0, 2], 0.6)  # no light in the plate: the rendered room
    np.testing.assert_allclose(out[0, 3], 1.2)  # brighter than the plate off the body: at most twice the room
    with pytest.raises(ValueError, match="not finite"):
        into_rendered_room(t, p * np.nan, e, mask)


def test_the_target_in_the_rendered_room_matches_the_model(mi, rooms):
    real, plain = rooms
    body = load_body(default_body_path())
    q = body.variables.pack({"pelvis_vertical": 1.0, "twist": 20.0, "l_arm_abduction": 60.0}, display=True)
    with_body, model = Scene(real, body), Scene(plain, body)
    with_body.set_pose(q)
    model.set_pose(q)
    rt, rm = Renderer(with_body), Renderer(model)
    pe, pp = Renderer(Scene(plain, None)), Renderer(Scene(real, None))
    for c in range(2):
        t, r, r2 = rt.image(c, spp=256, seed=2), rm.image(c, spp=256, seed=3), rm.image(c, spp=256, seed=7)
        real_plate = pp.image(c, spp=256, seed=4)
        moved = into_rendered_room(t, real_plate, pe.image(c, spp=256, seed=5))
        noise = np.abs(r2 - r).mean()  # two renders of the same model image
        before, after = np.abs(t - r).mean() - noise, np.abs(moved - r).mean() - noise
        assert after < (0.2 if c == 0 else 0.6) * before, (c, noise, before, after)  # camera 0 sees the wall
        mask = rm.mask(c)
        assert (body_mask(t, real_plate) & mask).sum() > 0.85 * mask.sum()  # the performer, found against clutter


def test_the_tracker_scores_a_dataset_with_plates_in_the_rendered_room(mi, rooms, tmp_path):
    """A dataset of real-room images with plates and the plain room as its scene: the
    tracker's targets are the images put into the rendered room, and it says so."""
    from mitrack.data.dataset import Dataset
    from mitrack.data.stages import StagePlan
    from mitrack.io.colour import decode
    from mitrack.io.files import encode_srgb8
    from mitrack.track.config import RenderSettings
    from mitrack.track.run import TrackConfig, Tracker

    real, plain = rooms
    body = load_body(default_body_path())
    q = body.variables.pack({"pelvis_vertical": 1.0, "twist": 20.0}, display=True)
    scene = Scene(real, body)
    scene.set_pose(q)
    r, empty = Renderer(scene), Renderer(Scene(real, None))
    names = [c.name for c in plain.cameras]
    for c, name in enumerate(names):
        write_png(tmp_path / f"cam{name}" / "0000.png", encode_srgb8(r.image(c, spp=32, seed=1)))
        write_png(tmp_path / "plates" / f"cam{name}.png", encode_srgb8(empty.image(c, spp=32, seed=2)))
    sizes = tuple(tuple(c.size) for c in plain.cameras)
    ds = Dataset(tmp_path, "plates", 25.0, 1, 0, tuple(names), sizes, "cam{camera}/{frame:04d}.png", "sRGB",
                 str(scenes_dir() / "tiny-test.toml"), str(default_body_path()), None,
                 {"pelvis_vertical": 1.0, "twist": 20.0}, StagePlan.default(body.variables.names, body),
                 plates={n: f"plates/cam{n}.png" for n in names})  # fmt: skip
    ds.save()
    ds = Dataset.load(tmp_path)
    said = []
    tr = Tracker(ds, TrackConfig(render=RenderSettings(scale=1.0, spp=8, ad_spp=8)), log=said.append)
    assert any("background plates for front, side" in line for line in said)
    for c, (got, rendered) in enumerate(zip(tr.targets(0, 1.0), tr.plate(1.0))):
        image = decode(ds.image(0, c), "sRGB").astype(np.float32)
        np.testing.assert_allclose(got, into_rendered_room(image, ds.plate(c, sizes[c]), rendered), atol=1e-6)
        assert np.abs(got - image).mean() > 1e-3  # the clutter was replaced
