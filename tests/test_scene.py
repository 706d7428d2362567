import math

import numpy as np
import pytest

from mitrack.io.toml import InputError, scenes_dir
from mitrack.render.lighting import Spotlight, blackbody_rgb, white_balance_gains
from mitrack.render.scene import load_scene

SCENE = scenes_dir() / "synthetic-3view.toml"


def test_shipped_scenes_load():
    s = load_scene(SCENE)
    assert [c.name for c in s.cameras] == ["front", "side", "top"]
    assert all(c.size == (768, 576) for c in s.cameras)
    assert len(s.lamps) == 2 and all(lamp.power_w == 2000 for lamp in s.lamps)
    # both lamps stand on the performer's right (-y), one in front (+x), one behind
    assert all(lamp.position[1] < 0 for lamp in s.lamps)
    assert sorted(np.sign([lamp.position[0] for lamp in s.lamps])) == [-1, 1]
    tiny = load_scene(scenes_dir() / "tiny-test.toml")
    assert max(c.size[0] for c in tiny.cameras) <= 160


def test_tungsten_colour_and_intensity():
    rgb = np.array(blackbody_rgb(3200))
    assert rgb[0] > rgb[1] > rgb[2]
    np.testing.assert_allclose(rgb / rgb[0], [1, 0.516, 0.194], atol=0.02)  # conventions.md
    assert np.dot([0.2126, 0.7152, 0.0722], rgb) == pytest.approx(1.0)
    np.testing.assert_allclose(white_balance_gains(3200) * rgb, rgb[1])
    lamp = Spotlight("a", np.zeros(3), np.array([0, 0, -1.0]), 2000, 3200, 30, 20, 27)
    omega = 2 * math.pi * (1 - math.cos(math.radians(25)))
    assert lamp.luminous_intensity_cd == pytest.approx(27 * 2000 / omega)
    assert lamp.intensity_towards([0, 0, -5]) == 1.0
    assert lamp.intensity_towards([5, 0, -1]) == 0.0


def _edit(tmp_path, old, new):
    text = SCENE.read_text()
    assert old in text
    p = tmp_path / "scene.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_unknown_key_is_an_error(tmp_path):
    p = _edit(tmp_path, "ambient = 0.02", "ambiant = 0.02")
    with pytest.raises(InputError, match=r"scene\.toml: environment\.ambiant: unknown key"):
        load_scene(p)


def test_non_rotation_matrix_is_an_error(tmp_path):
    text = SCENE.read_text()
    start = text.index("rotation = [", text.index('name = "side"'))
    end = text.index("\n", start)
    p = tmp_path / "scene.toml"
    p.write_text(text[:start] + "rotation = [[1, 0, 0], [0, 2, 0], [0, 0, 1]]" + text[end:])
    with pytest.raises(InputError, match=r"camera\[1\]\.rotation: not a rotation matrix"):
        load_scene(p)


def test_bad_lamp_values(tmp_path):
    p = _edit(tmp_path, "beam_deg = 22.0", "beam_deg = 40.0")
    with pytest.raises(InputError, match=r"lamp\[0\]\.beam_deg: must not exceed cutoff_deg"):
        load_scene(p)
    p = _edit(tmp_path, "power_w = 2000.0", "power_w = -5.0")
    with pytest.raises(InputError, match=r"lamp\[0\]\.power_w: must be >= 0"):
        load_scene(p)


def test_malformed_toml(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[scene\nname = 1")
    with pytest.raises(InputError, match="bad.toml: malformed TOML"):
        load_scene(p)
