"""Camera gains and body colours fitted to images (mitrack.score.photometric)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mitrack.render.renderer import Renderer
from mitrack.render.scene import Scene, load_scene
from mitrack.score.photometric import (
    delta_e_2000,
    fit_gains,
    fit_photometry,
    sample_colours,
    write_body_colours,
)

ROOM = Path(__file__).parent / "data" / "tiny-room.toml"
POSE = {"pelvis_vertical": 1.0, "l_arm_abduction": 40.0, "r_arm_abduction": 40.0, "twist": 30.0}
SCALE = 2.5  # 300 x 225 pixels: a few dozen pixels on most parts
GAINS = np.array([[1.1, 0.95, 1.05], [1 / 1.1, 1 / 0.95, 1 / 1.05]])  # up to 20 % apart, geometric mean 1


@pytest.fixture(scope="module")
def body():
    from mitrack.body.model import default_body_path, load_body

    return load_body(default_body_path())


@pytest.fixture(scope="module")
def painted(body):
    """The body with colours unlike the default's (seeded), and its truth reflectances."""
    rng = np.random.default_rng(7)
    colours = rng.uniform(0.15, 0.8, (len(body.ellipsoids), 3))
    return replace(body, ellipsoids=[replace(e, colour=c) for e, c in zip(body.ellipsoids, colours)]), colours


@pytest.fixture(scope="module")
def targets(mi, painted):
    """Path-traced images of the painted body at :data:`POSE`, per camera."""
    scene = Scene(load_scene(ROOM), painted[0], scale=SCALE)
    scene.set_pose(scene.body.variables.pack(POSE, display=True))
    r = Renderer(scene)
    return [r.image(c, spp=32, seed=5 + c, integrator="path") for c in range(len(scene.cameras))]


def test_gains_are_fitted_through_the_mask_within_two_percent(mi, body, rng):
    scene = Scene(load_scene(ROOM), body)
    scene.set_pose(body.variables.pack(POSE, display=True))
    r = Renderer(scene)
    models = [r.image(c, spp=8, seed=1, integrator="studio") for c in range(2)]
    masks = [r.mask(c) for c in range(2)]
    targets = []
    for m, g, k in zip(models, GAINS, masks):
        t = m * g + rng.normal(0.0, 0.03 * m[k].mean(), m.shape)
        t[np.argwhere(k)[:5].T.tolist()] = 1.0  # a few blown-out pixels
        targets.append(t)
    np.testing.assert_allclose(fit_gains(models, targets, masks), GAINS, rtol=0.02)
    with pytest.raises(ValueError, match="fit_gains.*camera 1.*fewer than"):
        fit_gains(models, targets, [masks[0], np.zeros_like(masks[1])])


def test_colours_sampled_back_within_ciede2000_3(mi, body, painted, targets):
    truth = painted[1]
    scene = Scene(load_scene(ROOM), body, scale=SCALE)  # the default colours: sampling must not depend on them
    q = body.variables.pack(POSE, display=True)
    sample = sample_colours(Renderer(scene), [(q, targets)], spp=16)
    seen = sample.seen(30)
    assert seen.sum() >= 10, sample.pixels.sum(0)
    de = delta_e_2000(sample.reflectance[seen], truth[seen])
    assert np.max(de) < 3.0, dict(zip(np.array(sample.part_names)[seen], de))
    assert np.median(sample.delta_e[seen]) < 2.0  # the cameras see the same colours
    np.testing.assert_array_equal(scene.params["body.vertex_color"], scene.mesh.colours.astype(np.float32).ravel())


def test_gains_and_colours_together(mi, body, painted, targets, tmp_path):
    from mitrack.body.model import load_body

    truth = painted[1]
    targets = [im * g for im, g in zip(targets, GAINS)]
    q = body.variables.pack(POSE, display=True)
    fit = fit_photometry(Renderer(Scene(load_scene(ROOM), body, scale=SCALE)), [(q, targets)], spp=16)
    np.testing.assert_allclose(fit.gains, GAINS, rtol=0.02)
    seen = fit.after.seen(30)
    assert np.max(delta_e_2000(fit.after.reflectance[seen], truth[seen])) < 3.0
    assert np.nanmedian(fit.after.delta_e[seen]) < np.nanmedian(fit.before.delta_e[seen])  # cameras agree better
    out = write_body_colours(body.path, fit.after.reflectance, tmp_path / "body.toml", note="(test)")
    written = load_body(out)
    np.testing.assert_allclose(written.ellipsoids[3].colour, np.clip(fit.after.reflectance[3], 0, 1), atol=1e-6)


def test_channel_gains_are_recorded_in_the_scene(tmp_path):
    from mitrack.render.scene_file import write_channel_gains

    out = write_channel_gains(ROOM, GAINS, tmp_path / "scene.toml")
    spec, base = load_scene(out), load_scene(ROOM)
    np.testing.assert_allclose(spec.channel_gains, GAINS, rtol=1e-5)
    np.testing.assert_allclose(spec.camera_gains, base.camera_gains * GAINS, rtol=1e-5)
    assert base.channel_gains is None
    np.testing.assert_allclose(base.with_channel_gains(GAINS).camera_gains, spec.camera_gains, rtol=1e-5)
    with pytest.raises(ValueError, match="with_channel_gains"):
        base.with_channel_gains(GAINS[:1])


def test_colours_command_writes_a_body_and_a_scene(mi, tmp_path, capsys):
    from mitrack.body.model import default_body_path, load_body
    from mitrack.cli import main

    (tmp_path / "motion.csv").write_text(
        "frame,time_s,pelvis_vertical_m,l_arm_abduction_deg,l_foot_elevation_deg,r_foot_elevation_deg\n"
        "0,0.0,1.0,40,80,80\n"
    )
    assert main(["synth", "--motion", str(tmp_path / "motion.csv"), "--scene", "scenes/tiny-test.toml",
                 "--out", str(tmp_path / "ds"), "--spp", "8", "--no-progress"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["colours", str(tmp_path / "ds"), "--out", str(tmp_path / "body.toml"), "--spp", "4",
                 "--min-pixels", "10", "--scene-out", str(tmp_path / "scene.toml")]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "camera gains" in out and "dE2000" in out and "thorax_chest" in out
    assert "gains through the body's mask: the dataset has no plate for every camera" in out
    assert main(["colours", str(tmp_path / "ds"), "--out", str(tmp_path / "b.toml"), "--gains", "floor"]) == 2
    assert "--gains floor: " in (err := capsys.readouterr().err) and "has no plate for every camera" in err
    assert len(load_body(tmp_path / "body.toml").ellipsoids) == 33
    assert load_scene(tmp_path / "scene.toml").channel_gains.shape == (2, 3)
    assert main(["colours", str(tmp_path / "ds"), "--out", str(tmp_path / "b.toml"), "--fields", "5"]) == 2
    assert "--fields: must be in 1..1" in capsys.readouterr().err
    smooth = default_body_path(smooth=True)
    assert main(["colours", str(tmp_path / "ds"), "--out", str(tmp_path / "c.toml"), "--spp", "2",
                 "--min-pixels", "10", "--gains", "none", "--shading-body", str(smooth)]) == 0  # fmt: skip
    assert f"shading from {smooth}" in capsys.readouterr().out
    (tmp_path / "other.toml").write_text(smooth.read_text().replace('name = "twist"', 'name = "turn"'))
    assert main(["colours", str(tmp_path / "ds"), "--out", str(tmp_path / "d.toml"),
                 "--shading-body", str(tmp_path / "other.toml")]) == 2  # fmt: skip
    assert "--shading-body: " in (err := capsys.readouterr().err) and "its variables differ" in err
    _colours_at_a_run(main, tmp_path, capsys)
    _colours_with_plates(main, tmp_path, capsys)


def _colours_at_a_run(main, tmp_path, capsys):
    """``--run``: the fields sampled at a run's tracked poses (here the truth's, which is the
    dataset's initial pose: the same colours), its flagged fields left out; a run without a
    field to sample is one line and exit 2."""
    argv = ["colours", str(tmp_path / "ds"), "--spp", "4", "--min-pixels", "10", "--gains", "none"]
    assert main(argv + ["--out", str(tmp_path / "initial.toml")]) == 0
    initial = _pixels_and_colours(capsys.readouterr().out, tmp_path / "initial.toml")
    lines = (tmp_path / "ds" / "truth.csv").read_text().splitlines()
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "track.csv").write_text(f"{lines[0]},score,flag\n{lines[1]},0.01,0\n")
    assert main(argv + ["--out", str(tmp_path / "run.toml"), "--run", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert f"1 field(s) at the tracked poses of {tmp_path / 'run'}" in out
    at_run = _pixels_and_colours(out, tmp_path / "run.toml")
    assert at_run[0] == initial[0] and all(np.allclose(at_run[1][n], initial[1][n]) for n in initial[1])
    (tmp_path / "run" / "track.csv").write_text(f"{lines[0]},score,flag\n{lines[1]},0.01,1\n")
    assert main(argv + ["--out", str(tmp_path / "x.toml"), "--run", str(tmp_path / "run")]) == 2
    assert "holds no unflagged field among the dataset's first 1" in capsys.readouterr().err
    assert main(argv + ["--out", str(tmp_path / "x.toml"), "--run", str(tmp_path / "nowhere")]) == 2
    assert "--run: " in (err := capsys.readouterr().err) and "no track.csv there" in err
    assert not (tmp_path / "x.toml").exists()


def _pixels_and_colours(out: str, body_path) -> tuple[dict, dict]:
    """Per part, the pixels per camera that ``mitrack colours`` printed, and the written colours."""
    from mitrack.body.model import load_body

    rows = [ln.split() for ln in out.splitlines()]
    pixels = {r[0]: (int(r[1]), int(r[2])) for r in rows if len(r) > 3 and r[1].isdigit() and r[2].isdigit()}
    return pixels, {e.name: np.asarray(e.colour) for e in load_body(body_path).ellipsoids}


def _colours_with_plates(main, tmp_path, capsys):
    """With a plate per camera (the empty room, rendered), only the performer's pixels are
    sampled: no part gains pixels, some lose them, and the colours stay those without."""
    from mitrack.data.dataset import Dataset
    from mitrack.io.files import encode_srgb8, write_png

    argv = ["colours", str(tmp_path / "ds"), "--spp", "8", "--min-pixels", "10", "--gains", "none"]
    assert main(argv + ["--out", str(tmp_path / "no-plates.toml")]) == 0
    before = _pixels_and_colours(capsys.readouterr().out, tmp_path / "no-plates.toml")
    ds = Dataset.load(tmp_path / "ds")
    scene = Scene(ds.load_scene(), None, scale=ds.image_sizes[0][0] / ds.load_scene().cameras[0].size[0])
    plates = {}
    for c, cam in enumerate(ds.cameras):
        write_png(tmp_path / "ds" / "plates" / f"{cam}.png", encode_srgb8(Renderer(scene).image(c, spp=32, seed=3)))
        plates[cam] = f"plates/{cam}.png"
    replace(ds, plates=plates).save()
    assert main(argv + ["--out", str(tmp_path / "plates.toml")]) == 0
    out = capsys.readouterr().out
    assert "pixels of the performer only (plates)" in out
    after = _pixels_and_colours(out, tmp_path / "plates.toml")
    common = [n for n in before[0] if n in after[0] and min(sum(before[0][n]), sum(after[0][n])) >= 10]
    assert len(common) >= 6
    assert all(a <= b for n in common for a, b in zip(after[0][n], before[0][n]))
    assert sum(sum(after[0][n]) for n in common) < sum(sum(before[0][n]) for n in common)
    de = delta_e_2000(np.array([after[1][n] for n in common]), np.array([before[1][n] for n in common]))
    assert np.median(de) < 1.0, dict(zip(common, de.round(2)))
    # With plates and a floor the gains come from the floor: the plates were rendered with the
    # scene's own gains, so the relative gains written are 1.
    argv[argv.index("none")] = "auto"
    assert main(argv + ["--out", str(tmp_path / "floor.toml"), "--scene-out", str(tmp_path / "floor-scene.toml")]) == 0
    assert "gains from the floor of the plates" in capsys.readouterr().out
    np.testing.assert_allclose(load_scene(tmp_path / "floor-scene.toml").channel_gains, 1.0, rtol=0.01)


@pytest.fixture(scope="module")
def smooth_targets(mi, body):
    """Images of the smooth twin (lofts) at :data:`POSE`, each segment one colour (seeded),
    and the colour each of the tracking body's ellipsoids should get: its segment's."""
    from mitrack.body.model import default_body_path, load_body

    smooth = load_body(default_body_path(smooth=True))
    rng = np.random.default_rng(11)
    by_segment = {s.name: rng.uniform(0.15, 0.8, 3) for s in smooth.segments}
    names = [s.name for s in smooth.segments]
    smooth = replace(smooth, lofts=[replace(lo, colour=by_segment[names[lo.segment]]) for lo in smooth.lofts])
    scene = Scene(load_scene(ROOM), smooth, scale=SCALE)
    scene.set_pose(scene.body.variables.pack(POSE, display=True))
    r = Renderer(scene)
    images = [r.image(c, spp=32, seed=5 + c, integrator="path") for c in range(len(scene.cameras))]
    truth = np.array([by_segment[body.segments[e.segment].name] for e in body.ellipsoids])
    return smooth, images, truth


def test_a_smooth_twin_gives_the_shading_of_a_smooth_performer(mi, body, smooth_targets, tmp_path):
    """A smooth performer's colours, sampled through the ellipsoids' parts: the ellipsoids'
    own shading (bands between stacked ellipsoids) misses them, the twin's does not."""
    from mitrack.body.model import load_body

    smooth, images, truth = smooth_targets
    q = body.variables.pack(POSE, display=True)
    renderer = Renderer(Scene(load_scene(ROOM), body, scale=SCALE))
    twin = Renderer(Scene(load_scene(ROOM), smooth, scale=SCALE))
    own = sample_colours(renderer, [(q, images)], spp=16)
    shaded = sample_colours(renderer, [(q, images)], spp=16, shading_renderer=twin)
    seen = own.seen(30) & shaded.seen(30)
    assert seen.sum() >= 10, shaded.pixels.sum(0)
    de_own, de_twin = (delta_e_2000(s.reflectance[seen], truth[seen]) for s in (own, shaded))
    # parts over two segments' colours (the hips' ellipsoid over the thighs) miss either way
    assert np.median(de_twin) < min(1.5, 0.6 * np.median(de_own)), (de_twin.round(1), de_own.round(1))
    assert np.sum(de_twin > 3.0) <= 0.5 * np.sum(de_own > 3.0), (de_twin.round(1), de_own.round(1))
    # the target's foreground: a camera whose performer pixels are none samples nothing
    h, w = images[0].shape[:2]
    fg = [[np.zeros((h, w), bool), np.ones((h, w), bool)]]
    only = sample_colours(renderer, [(q, images)], spp=16, shading_renderer=twin, foreground=fg)
    assert only.pixels[0].sum() == 0 and np.array_equal(only.pixels[1], shaded.pixels[1])
    (tmp_path / "other.toml").write_text(Path(smooth.path).read_text().replace('name = "twist"', 'name = "turn"'))
    other = Renderer(Scene(load_scene(ROOM), load_body(tmp_path / "other.toml"), scale=SCALE))
    with pytest.raises(ValueError, match="shading body's variables differ"):
        sample_colours(renderer, [(q, images)], spp=1, shading_renderer=other)
