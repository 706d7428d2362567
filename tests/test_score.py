import numpy as np
import pytest

from mitrack.score.difference import (
    ScoreSettings,
    decode,
    encode,
    pixel_difference,
    score,
    score_view,
    score_view_dr,
)  # fmt: skip


def images(rng, h=12, w=16):
    a = rng.uniform(0.05, 0.9, (h, w, 3)).astype(np.float32)
    mask = np.zeros((h, w), bool)
    mask[3:9, 4:12] = True
    return a, mask


def test_identical_images_score_zero(rng):
    a, mask = images(rng)
    for region in ("masked", "full"):
        assert score_view(a, a, mask, ScoreSettings(region=region)) == 0.0


def test_masked_score_ignores_pixels_outside_the_mask(rng):
    a, mask = images(rng)
    b = a.copy()
    b[~mask] = rng.uniform(0, 1, b[~mask].shape)
    s = ScoreSettings(region="masked")
    assert score_view(a, b, mask, s) == 0.0
    assert score_view(a, b, mask, ScoreSettings(region="full")) > 0.01


def test_score_grows_with_a_known_offset(rng):
    a, mask = images(rng)
    s = ScoreSettings(w_rgb=1.0, w_norm=0.0)
    vals = [score_view(a, a + k, mask, s) for k in (0.01, 0.02, 0.04)]
    np.testing.assert_allclose(vals, [0.01, 0.02, 0.04], rtol=1e-5)  # L1 of a uniform offset
    # an intensity change leaves normalised rgb unchanged but raw RGB not
    n = ScoreSettings(w_rgb=0.0, w_norm=1.0, eps=0.0)
    assert score_view(a, 2 * a, mask, n) == pytest.approx(0.0, abs=1e-7)
    assert score_view(a, 2 * a, mask, ScoreSettings()) > 0.05
    # a colour change of equal intensity is seen by the normalised term
    c = a[..., [1, 2, 0]]
    assert score_view(a, c, mask, n) > 0.01


def test_empty_mask_scores_infinite(rng):
    a, mask = images(rng)
    assert score_view(a, a, np.zeros_like(mask)) == float("inf")


def test_mean_over_cameras(rng):
    a, mask = images(rng)
    s = ScoreSettings(w_rgb=1, w_norm=0)
    assert score([a, a], [a, a + 0.1], [mask, mask], s) == pytest.approx(0.05, rel=1e-5)


def test_transfer_round_trips():
    v = np.linspace(0, 1, 256)
    for t in ("sRGB", "BT.709", "linear"):
        np.testing.assert_allclose(encode(decode(v.astype(np.float32), t), t), v, atol=1e-5)
    u8 = np.array([[[0, 128, 255]]], np.uint8)
    lin = decode(u8, "sRGB")
    assert lin[0, 0, 0] == 0 and lin[0, 0, 2] == pytest.approx(1.0) and 0.2 < lin[0, 0, 1] < 0.23
    with pytest.raises(ValueError, match="transfer must be one of"):
        decode(u8, "gamma22")


def test_drjit_score_matches_numpy(mi, rng):
    a, mask = images(rng)
    b = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1).astype(np.float32)
    for region in ("masked", "full"):
        s = ScoreSettings(region=region)
        ref = score_view(a, b, mask, s)
        got = score_view_dr(mi.TensorXf(a), mi.TensorXf(b), mask, s)
        assert float(np.array(got).ravel()[0]) == pytest.approx(ref, rel=1e-5)
    np.testing.assert_allclose(pixel_difference(a, a), 0)


def test_bad_settings():
    with pytest.raises(ValueError, match="region must be one of"):
        ScoreSettings(region="mask")


def test_window_score_uses_the_fixed_region(rng):
    a, mask = images(rng)
    b = a.copy()
    b[0, 0] += 0.5  # outside the window: ignored
    s = ScoreSettings(region="window")
    assert score_view(a, b, mask, s) == 0.0
    b[5, 5] += 0.3  # inside: mean over the window's 48 pixels
    raw = ScoreSettings(region="window", w_rgb=1, w_norm=0)
    assert score_view(a, b, mask, raw) == pytest.approx(0.3 / 48, rel=1e-4)


def test_region_of_interest_finds_the_body_and_dilates(rng):
    from mitrack.score.difference import region_of_interest

    plate = np.full((40, 50, 3), 0.2, np.float32) + rng.normal(0, 0.005, (40, 50, 3)).astype(np.float32)
    target = plate.copy()
    target[10:20, 20:26] = [0.6, 0.3, 0.2]  # the "body"
    roi = region_of_interest(target, plate, margin_px=3)
    assert roi[10:20, 20:26].all()
    assert roi[8, 23] and roi[15, 17] and not roi[15, 14]  # dilated by 3 px, not more
    assert roi.sum() < 0.2 * roi.size
    extra = np.zeros((40, 50), bool)
    extra[30:33, 40:43] = True  # the model's start mask is always inside the window
    assert region_of_interest(target, plate, 0, extra)[31, 41]


def test_foreground_drops_render_noise_and_keeps_a_thin_limb_on_a_dark_wall(rng):
    from mitrack.score.difference import foreground, near_mask

    h, w = 120, 160
    plate = np.full((h, w, 3), 0.03, np.float32)  # a dark back wall...
    plate[80:] = 0.3  # ...and a lit floor
    target = plate * (1 + rng.normal(0, 0.05, (h, w, 3))).astype(np.float32)  # path-tracing noise
    speckle = rng.random((h, w)) < 0.003  # fireflies: isolated bright pixels
    target[speckle] *= 3.0
    target[20:60, 70:90] = [0.05, 0.08, 0.3]  # torso, dark blue against the dark wall
    target[30:32, 30:70] = [0.06, 0.04, 0.03]  # a 2-px arm in shadow: 2x the wall's brightness
    target[95:105, 100:140] *= 0.4  # the body's shadow on the floor, 0.6 m away
    fg = foreground(target, plate)
    assert fg[22:58, 72:88].all() and fg[30:32, 35:65].mean() > 0.9
    objects = np.zeros((h, w), bool)
    objects[18:62, 28:92] = objects[93:107, 98:142] = True
    raw = foreground(target, plate, blur_px=0, min_area=0)  # no blur, no area filter
    assert (raw & ~objects).mean() > 0.002  # the fireflies...
    assert (fg & ~objects).mean() < 0.4 * (raw & ~objects).mean()  # ...mostly gone
    assert fg[97:103, 105:135].mean() > 0.9  # shadows count by default...
    no_sh = foreground(target, plate, shadows=False)
    assert no_sh[97:103, 105:135].mean() < 0.1 and no_sh[22:58, 72:88].all()  # ...or not
    model = np.zeros((h, w), bool)
    model[25:55, 72:88] = True
    near = near_mask(fg, model, 5)  # the regions touching the model: body and arm, not shadow
    assert near[30:32, 35:65].mean() > 0.9 and near[95:105].sum() == 0


def test_shadow_touching_the_feet_is_not_body_but_grey_legs_on_the_floor_are(rng):
    """At a take-off the cast shadow joins the feet (near_mask cannot drop it); the legs,
    grey like the floor and darker than it, must stay where the model is."""
    from mitrack.score.difference import foreground, near_mask, without_shadows

    h, w = 120, 160
    plate = np.full((h, w, 3), 0.3, np.float32)  # a lit grey floor seen from above
    plate[..., 2] = 0.28
    target = plate * (1 + rng.normal(0, 0.02, (h, w, 3))).astype(np.float32)
    target[40:80, 70:76] = plate[40:80, 70:76] * 0.6  # a grey leg, darker than the floor
    target[80:84, 70:76] = [0.25, 0.22, 0.2]  # the foot
    target[84:90, 60:150] = plate[84:90, 60:150] * 0.3  # the shadow, from the foot outwards
    model = np.zeros((h, w), bool)
    model[42:83, 69:77] = True  # the model's leg and foot, 2 px off
    fg = foreground(target, plate)
    assert fg[84:90, 80:150].mean() > 0.9  # the shadow is foreground...
    assert near_mask(fg, model, 5)[84:90, 80:150].mean() > 0.9  # ...and touches the foot
    body = without_shadows(fg, target, plate, model, 3)
    assert body[84:90, 90:150].sum() == 0  # shadow beyond 3 px of the model: gone
    assert body[40:80, 70:76].mean() > 0.95  # the leg (shadow-coloured, but on the model): kept
