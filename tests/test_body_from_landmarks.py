"""A body scaled from landmarks (mitrack.body.from_landmarks), written and read back."""

import numpy as np
import pytest

from mitrack.body.from_landmarks import LENGTH_ENDS, measure_lengths, scale_body, write_body
from mitrack.body.ik import solve_ik
from mitrack.body.model import default_body_path, load_body
from mitrack.body.points import POINT_NAMES, body_points, point_offsets
from mitrack.data.motion import generate
from mitrack.data.presets import PRESETS
from mitrack.io.errors import InputError
from mitrack.io.landmarks import Landmarks


@pytest.fixture(scope="module")
def truth():
    return load_body(default_body_path(smooth=True))


@pytest.fixture(scope="module")
def star(truth):
    m = generate(PRESETS["star-jump"](), truth)
    return m, body_points(truth, m.q)


def _lengths(body):
    """Joint offsets of the non-root segments and the end lengths, metres."""
    _, _, off = point_offsets(body, list(LENGTH_ENDS.values()))
    return np.array([np.linalg.norm(s.origin) for s in body.segments[1:]] + list(np.linalg.norm(off, axis=1)))


@pytest.mark.parametrize("scale", [1.0, 1.08, 0.9])
def test_lengths_of_the_synthetic_truth(truth, star, scale, tmp_path):
    m, x = star
    lm = Landmarks(POINT_NAMES, m.frames, m.times, scale * x, m.fps, "synthetic")
    doc, info = scale_body(lm, mass=70.0, name="performer")
    body = load_body(write_body(doc, tmp_path / "performer.toml"))
    assert body.name == "performer" and info["unmeasured"] == []
    err_mm = 1e3 * np.abs(_lengths(body) - scale * _lengths(truth))
    assert err_mm.max() < 5.0, err_mm
    assert body.mass == pytest.approx(70.0, abs=1e-3)
    assert len(body.ellipsoids) == 33 and body.variables.names == truth.variables.names
    # widths follow: a scaled performer's thigh is as much wider as it is longer
    tmpl = load_body(default_body_path())
    thigh = [e for e in body.ellipsoids if e.name == "l_thigh_proximal"][0]
    thigh0 = [e for e in tmpl.ellipsoids if e.name == "l_thigh_proximal"][0]
    assert thigh.semi_axes[0] / thigh0.semi_axes[0] == pytest.approx(scale, rel=1e-3)


def test_the_scaled_body_fits_the_landmarks_by_ik(truth, star, tmp_path):
    m, x = star
    lm = Landmarks(POINT_NAMES, m.frames[:4], m.times[:4], 1.08 * x[:4], m.fps, "synthetic")
    body = load_body(write_body(scale_body(lm)[0], tmp_path / "b.toml"))
    # the heels are not used for scaling (their place is the template's foot shape): weight 0
    r = solve_ik(body, lm, weights={"l_heel": 0.0, "r_heel": 0.0})
    heels = [POINT_NAMES.index("l_heel"), POINT_NAMES.index("r_heel")]
    assert np.nanmax(np.delete(r.residual_mm, heels, axis=1)) < 1.0
    assert np.nanmax(r.residual_mm[:, heels]) < 15.0


def test_noise_and_missing_pairs(truth, star, rng, tmp_path):
    m, x = star
    noisy = x + rng.normal(0.0, 0.010, x.shape)
    lm = Landmarks(POINT_NAMES, m.frames, m.times, noisy, m.fps, "synthetic")
    doc, info = scale_body(lm, template=truth)
    body = load_body(write_body(doc, tmp_path / "noisy.toml"))
    err_mm = 1e3 * np.abs(_lengths(body) - _lengths(truth))
    print(
        f"\nbody from landmarks, 10 mm noise, {len(m.frames)} frames: lengths within "
        f"{np.median(err_mm):.1f} mm (median), {err_mm.max():.1f} mm (max)"
    )
    assert err_mm.max() < 15.0
    assert len(body.lofts) == len(truth.lofts)
    # without the sternoclaviculars the clavicles follow the shoulder width
    keep = [n for n in POINT_NAMES if "sternoclavicular" not in n]
    lm2 = Landmarks(tuple(keep), m.frames, m.times, x[:, [POINT_NAMES.index(n) for n in keep]], m.fps, "s")
    doc, info = scale_body(lm2)
    assert info["unmeasured"] == ["l_clavicle", "r_clavicle", "l_upper_arm", "r_upper_arm"]
    lengths = measure_lengths(lm2, truth)
    assert lengths["shoulder_width"][1] == len(m.frames)


def test_no_usable_pair_is_an_error():
    lm = Landmarks(("pelvis", "l_knee"), np.arange(2), np.zeros(2) + [0, 1], np.full((2, 2, 3), np.nan), 1.0, "f.csv")
    with pytest.raises(InputError, match="no pair of joint centres"):
        scale_body(lm)
    with pytest.raises(InputError, match="--mass must be a positive"):
        scale_body(lm, mass=-3.0)
