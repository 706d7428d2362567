"""Room lights: area lights (ceiling panels), coloured ambient light, colour temperatures."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mitrack.io.errors import InputError
from mitrack.render.lighting import blackbody_rgb
from mitrack.render.renderer import Renderer
from mitrack.render.scene import Scene, Surface, load_scene

ROOM = Path(__file__).parent / "data" / "tiny-room.toml"


@pytest.fixture(scope="module")
def room():
    return load_scene(ROOM)


@pytest.fixture(scope="module")
def body():
    from mitrack.body.model import default_body_path, load_body

    return load_body(default_body_path())


def _patch(img, cam, point):
    u, v = np.round(cam.project(np.asarray(point, float)[None])[0]).astype(int)
    assert 2 <= u < cam.size[0] - 2 and 2 <= v < cam.size[1] - 2, (u, v)
    return img[v - 1 : v + 2, u - 1 : u + 2].mean()


def test_area_light_lights_the_floor_and_the_body_casts_its_shadow(mi, room, body):
    q = body.variables.pack({"pelvis_vertical": 1.0}, display=True)
    with_body, empty, dark = Scene(room, body), Scene(room, None), Scene(replace(room, area_lights=[]), None)
    with_body.set_pose(q)
    from mitrack.body.kinematics import Kinematics

    chest = Kinematics(body).joint_centres(q)[body.segment_index("thorax")]
    light = room.area_lights[0].centre
    shadow = light + light[2] / (light[2] - chest[2]) * (chest - light)  # on the floor z = 0
    beside = shadow + [0.0, -1.0, 0.0]
    cam = with_body.cameras[0]
    ib, ie, idark = (Renderer(s).image(0, spp=16, seed=2, integrator="studio") for s in (with_body, empty, dark))
    assert _patch(ie, cam, beside) > 3 * _patch(idark, cam, beside)  # the panel lights the floor
    assert _patch(ib, cam, shadow) < 0.6 * _patch(ie, cam, shadow)  # shadowed
    assert _patch(ib, cam, beside) == pytest.approx(_patch(ie, cam, beside), rel=0.1)  # not shadowed
    assert _patch(ib, cam, shadow) < 0.6 * _patch(ib, cam, beside)


def test_studio_estimates_the_area_light_as_path_tracing_does(mi, room, body):
    scene = Scene(replace(room, ambient=0.0, surfaces=room.surfaces[:1]), body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0}, display=True))
    r = Renderer(scene)
    ref = r.image(1, spp=256, seed=1, integrator="path")
    studio = r.image(1, spp=4, seed=1, integrator="studio")
    assert studio.mean() > 0.01
    assert studio.mean() == pytest.approx(ref.mean(), rel=0.1)  # path adds interreflections
    assert np.array_equal(studio, r.image(1, spp=4, seed=1, integrator="studio_projective"))


def test_coloured_ambient_tints_a_white_wall_by_its_colour(mi, room):
    wall = Surface("white", np.array([-2.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), (12.0, 6.0), np.ones(3))
    spec = replace(room, area_lights=[], surfaces=[wall])
    assert spec.ambient_colour is not None
    img = Renderer(Scene(spec, None)).image(1, spp=1, seed=0, integrator="studio")
    expected = spec.ambient_rgb * spec.camera_gains[1]
    np.testing.assert_allclose(img[45, 60], expected, rtol=1e-5)
    np.testing.assert_allclose(img[45, 60] / img[45, 60, 1], np.array(blackbody_rgb(4000.0)) / blackbody_rgb(4000.0)[1],
                               rtol=1e-5)  # fmt: skip


def test_ambient_as_a_float_or_rgb(tmp_path, room):
    assert load_scene(Path(__file__).parents[1] / "mitrack" / "scenes" / "tiny-test.toml").ambient_colour is None
    text = ROOM.read_text().replace(
        "ambient = 0.02\nambient_colour_temperature_k = 4000.0", "ambient = [0.03, 0.02, 0.01]"
    )
    (tmp_path / "rgb.toml").write_text(text)
    spec = load_scene(tmp_path / "rgb.toml")
    np.testing.assert_allclose(spec.ambient_rgb, [0.03, 0.02, 0.01], rtol=1e-12)
    (tmp_path / "bad.toml").write_text(
        text.replace("[0.03, 0.02, 0.01]", "[0.03, 0.02, 0.01]\nambient_colour_temperature_k = 3000")
    )
    with pytest.raises(InputError, match=r"bad.toml.*ambient_colour_temperature_k"):
        load_scene(tmp_path / "bad.toml")


def test_colour_temperatures_follow_colour_science():
    import colour

    for k in (3200.0, 6500.0):
        XYZ = colour.sRGB_to_XYZ(np.array(blackbody_rgb(k)), apply_cctf_decoding=False)
        xy = XYZ[:2] / XYZ.sum()
        np.testing.assert_allclose(xy, colour.temperature.CCT_to_xy(k, method="Kang 2002"), atol=2e-3)
    white, warm = np.array(blackbody_rgb(6500.0)), np.array(blackbody_rgb(3200.0))
    assert white.max() / white.min() < 1.07  # 6500 K: close to white
    assert warm[0] > warm[1] > warm[2] and warm[0] / warm[2] > 3  # 3200 K: reddish


def test_area_light_power_gives_the_lambertian_radiance(room):
    panel = room.area_lights[0]
    assert panel.radiance * np.pi * panel.area_m2 * 683.0 == pytest.approx(100.0 * 300.0)  # lm = eta P
    assert np.dot([0.2126, 0.7152, 0.0722], panel.rgb) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("power_w = 300.0", "power_w = 300.0\nradiance = 2.0", r"area_light.*power_w.*exactly one"),
        ("normal = [0.0, 0.0, -1.0]", "normal = [0.0, 0.0, -1.0]\naxis = [0.0, 0.0, 1.0]", r"axis.*parallel"),
        ("colour_temperature_k = 5600.0", "colour_temperature_k = 5600.0\ncolour = [1, 1, 1]", r"not both"),
        ("size = [1.2, 0.6]", "size = [1.2, -0.6]", r"size"),
    ],
)
def test_bad_area_lights_are_errors(tmp_path, old, new, match):
    text = ROOM.read_text()
    assert old in text
    (tmp_path / "room.toml").write_text(text.replace(old, new))
    with pytest.raises(InputError, match=match):
        load_scene(tmp_path / "room.toml")


def test_gradients_reach_the_pose_under_an_area_light(mi):
    from mitrack.score.gradcheck import AD_RATIO_BAND, FD_STEPS, gradient_table, tiny_objective

    obj, q = tiny_objective("full", "studio_projective", scene=ROOM)
    (row,) = gradient_table(obj, q, ["pelvis_vertical"], FD_STEPS)
    assert abs(row["fd"]) > 1e-4 and np.sign(row["ad_sign"]) == np.sign(row["fd"]), row
    lo, hi = AD_RATIO_BAND[row["kind"]]
    assert lo <= row["ratio"] <= hi, row


def test_baked_indirect_light_includes_the_area_light(mi, room, body):
    from mitrack.render.indirect import bake_indirect

    lit, dark = Scene(replace(room, ambient=0.0), body), Scene(replace(room, ambient=0.0, area_lights=[]), body)
    for s in (lit, dark):
        s.set_pose(body.variables.pack({"pelvis_vertical": 1.0}, display=True))
    a, b = bake_indirect(lit, samples=4), bake_indirect(dark, samples=4)
    assert np.all(np.isfinite(a)) and a.mean() > 0.0 and np.all(b == 0.0)  # the floor's bounce of the panel
