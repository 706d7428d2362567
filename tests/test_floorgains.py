"""Camera gains from the floor of the background plates (mitrack.score.floorgains)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mitrack.render.renderer import Renderer
from mitrack.render.scene import Scene, load_scene
from mitrack.score.floorgains import floor_gains

ROOM = Path(__file__).parent / "data" / "tiny-room.toml"
GAINS = np.array([[1.1, 0.95, 1.05], [1 / 1.1, 1 / 0.95, 1 / 1.05]])  # up to 20 % apart, geometric mean 1


@pytest.fixture(scope="module")
def plates(mi, tmp_path_factory):
    """The empty tiny room with a floor of random 25 cm squares, rendered through both cameras
    with :data:`GAINS` on top of their exposures: (plates, cameras, floor, the gains to find,
    the room file)."""
    from mitrack.io.files import encode_srgb8, write_png

    root = tmp_path_factory.mktemp("floor")
    squares = np.random.default_rng(3).uniform(0.05, 0.6, (64, 64, 3))
    write_png(root / "floor.png", encode_srgb8(squares.repeat(8, 0).repeat(8, 1)))  # 16 m of floor
    (root / "room.toml").write_text(ROOM.read_text().replace("colour = [0.30, 0.30, 0.28]", 'texture = "floor.png"', 1))
    spec = load_scene(root / "room.toml").with_channel_gains(GAINS)
    scene = Scene(spec, None, scale=1.0)
    r = Renderer(scene)
    images = [r.image(c, spp=16, seed=1 + c) for c in range(2)]
    floor = next(s for s in spec.surfaces if s.name == "floor")
    whole = np.asarray(spec.camera_gains, float)  # exposure x white balance x the gains above
    return images, scene.cameras, floor, whole / np.exp(np.log(whole).mean(0)), root / "room.toml"


def test_gains_from_the_floor_within_one_percent(plates):
    images, cameras, floor, expected, _ = plates
    fit = floor_gains(images, cameras, floor)
    np.testing.assert_allclose(fit.gains, expected, rtol=0.01)
    np.testing.assert_allclose(np.exp(np.log(fit.gains).mean(0)), 1.0, rtol=1e-9)
    assert fit.cells.min() >= 50  # both cameras see the same stretch of floor
    assert fit.spread.shape == (2, 3) and fit.spread.max() < 0.2


def test_an_object_on_the_floor_in_one_view_is_left_out(plates):
    """A bright crate over a few of one camera's floor cells does not move the gains."""
    images, cameras, floor, expected, _ = plates
    crate = images[0].copy()
    crate[60:75, 20:40] = 0.9
    np.testing.assert_allclose(floor_gains([crate, images[1]], cameras, floor).gains, expected, rtol=0.01)


def test_the_gains_do_not_depend_on_the_plates_resolution(plates):
    """Plates at twice the cameras' size: each cell's mean over its pixels, the same gains."""
    floor, expected, room = plates[2:]
    scene = Scene(load_scene(room).with_channel_gains(GAINS), None, scale=2.0)
    r = Renderer(scene)
    large = [r.image(c, spp=8, seed=5 + c) for c in range(2)]
    np.testing.assert_allclose(floor_gains(large, scene.cameras, floor).gains, expected, rtol=0.01)


def test_floor_gains_refuse_what_they_cannot_use(plates):
    images, cameras, floor = plates[:3]
    with pytest.raises(ValueError, match="sees 0 cells of floor"):
        floor_gains(images, cameras, replace(floor, centre=np.array([100.0, 100.0, 0.0])))
    with pytest.raises(ValueError, match="must be horizontal"):
        floor_gains(images, cameras, replace(floor, normal=np.array([1.0, 0.0, 0.0])))
    with pytest.raises(ValueError, match="need a plate for each of two or more cameras"):
        floor_gains(images[:1], cameras, floor)
    with pytest.raises(ValueError, match="camera side: plate"):
        floor_gains([images[0], images[1][:-1]], cameras, floor)
    bad = images[1].copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="camera side: the plate holds a value that is not finite"):
        floor_gains([images[0], bad], cameras, floor)
