"""The silhouette check (mitrack.score.silhouette) and the tracker's loss flag (mitrack.track.loss)."""

import math
from pathlib import Path

import numpy as np
import pytest

from mitrack.cli import main
from mitrack.data.dataset import Dataset
from mitrack.data.stages import Stage, StagePlan
from mitrack.score.silhouette import mismatch_regions, view_mismatch
from mitrack.track.run import TrackConfig, Tracker

PLATE_GREY = 0.3


def _scene_images(body_boxes, limb_box):
    """A plate, a target with a torso and a limb (bright red), and the part labels of the same
    body (part 0 torso, part 1 limb); boxes are (y0, y1, x0, x1)."""
    h, w = 80, 100
    plate = np.full((h, w, 3), PLATE_GREY, np.float32)
    target = plate.copy()
    labels = np.full((h, w), -1, np.int32)
    for part, (y0, y1, x0, x1) in enumerate([body_boxes, limb_box]):
        target[y0:y1, x0:x1] = (0.8, 0.2, 0.1)
        labels[y0:y1, x0:x1] = part
    return plate, target, labels


def test_a_model_that_matches_leaves_no_region():
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    outside, unexplained = mismatch_regions(target, plate, target, labels, radius_px=2)
    assert not outside.any() and not unexplained.any()


def test_a_one_pixel_sliver_is_opened_away():
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    wider = labels.copy()
    wider[20:60, 60] = 0  # the model one pixel wider than the body along its outline
    outside, unexplained = mismatch_regions(target, plate, target, wider, radius_px=2)
    assert not outside.any() and not unexplained.any()


def test_a_limb_out_of_place_is_outside_and_unexplained_on_its_segment():
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    model = np.full_like(labels, -1)
    model[20:60, 40:60] = 0
    model[40:46, 60:90] = 1  # the limb 20 px lower than the target's
    image = plate.copy()
    image[model >= 0] = (0.8, 0.2, 0.1)
    part_segment = np.array([0, 3])
    vm = view_mismatch("cam", target, plate, image, model, part_segment, metres_per_px=0.01, radius_m=0.02,
                       nearest_parts=np.array([False, True]))  # fmt: skip
    # each region is the limb's 6 x 30 px rectangle, 1 cm2 pixels: 180 cm2, less the corners the
    # opening rounds; the target's foreground is blurred by 0.7 px, one pixel wider all round
    assert vm.outside_m2 * 1e4 == pytest.approx(180.0, rel=0.1)
    assert 180.0 * 0.9 < vm.unexplained_m2 * 1e4 < 8 * 32 * 1.0
    assert vm.outside_segment == 3 and vm.unexplained_segment == 3


def test_a_shadow_in_the_target_is_not_unexplained_body():
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    target[62:75, 20:80] = 0.5 * PLATE_GREY  # a cast shadow on the floor: darker, the plate's colour
    outside, unexplained = mismatch_regions(target, plate, target * 0 + plate, labels, radius_px=2)
    assert not unexplained[62:75].any()


def test_model_pixels_the_plate_hides_are_not_outside():
    """A limb whose colour matches the wall is missing from the target's foreground; the model's
    render of it matches the wall too, so its pixels are no evidence of a loss."""
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    target[20:26, 60:90] = plate[20:26, 60:90]  # the target's limb, the wall's colour
    model = target.copy()
    outside, _ = mismatch_regions(target, plate, model, labels, radius_px=2)
    assert not outside.any()
    # the same limb drawn where it stands out is outside
    model[20:26, 60:90] = (0.8, 0.2, 0.1)
    outside, _ = mismatch_regions(target, plate, model, labels, radius_px=2)
    assert outside[20:26, 60:90].mean() > 0.5


# ---------------------------------------------------------------------------- in the tracker
MOTION = """\
frame,time_s,pelvis_vertical_m,l_arm_abduction_deg,r_arm_abduction_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,60,60,80,80
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("loss")
    (root / "motion.csv").write_text(MOTION)
    rc = main(["synth", "--motion", str(root / "motion.csv"), "--scene", "scenes/tiny-test.toml", "--out",
               str(root / "ds"), "--spp", "16", "--scale", "2", "--no-progress"])  # fmt: skip
    assert rc == 0
    return Dataset.load(root / "ds")


def test_the_truth_passes_and_an_arm_40_deg_off_is_lost_with_its_reason(tiny):
    cfg = TrackConfig.from_file(Path(__file__).parent / "data" / "tiny-track.toml")
    pelvis = ("pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist")
    arms = ("l_arm_abduction", "r_arm_abduction", "l_forearm_elevation", "r_forearm_elevation")
    plan = StagePlan((Stage("pelvis", pelvis), Stage("arms", arms)))
    tr = Tracker(tiny, cfg, plan=plan, log=lambda s: None)
    q = tiny.truth(tr.body).q[0]
    good = tr.loss.check(0, q, seed=3)
    assert not good["lost"] and good["reason"] == ""
    assert len(good["views"]) == len(tr.scene(cfg.render.scale).cameras)
    j = tr.V.index["l_arm_abduction"]
    bad = q.copy()
    bad[j] -= math.radians(40)
    check = tr.loss.check(0, bad, seed=3)
    assert check["lost"] and check["excess"] > 1.0
    assert "cm2" in check["reason"] and "arm" in check["reason"], check["reason"]
    # the recovery scans the named limb chain, not the torso
    names = [tr.V.variables[i].name for i in tr.loss.implicated(check)]
    assert names and set(names) <= {"l_arm_abduction", "l_forearm_elevation"}, names


def test_the_field_images_are_the_checks_renders(tiny, tmp_path):
    import cv2

    from mitrack.io.files import encode_srgb8
    from mitrack.render.renderer import Renderer, through_mask
    from mitrack.track.tracker import FieldResult

    cfg = TrackConfig.from_file(Path(__file__).parent / "data" / "tiny-track.toml")
    tr = Tracker(tiny, cfg, log=lambda s: None)
    q = tiny.truth(tr.body).q[0]
    tr.loss.check(0, q, seed=5)
    images, labels = tr.loss.renders_of(0, list(q))
    res = FieldResult(0, [float(x) for x in q], 0.0, {}, 0.0, 0, 0, [], {})
    n = Renderer.total_renders
    tr.save_images(tmp_path, res)
    assert Renderer.total_renders == n  # nothing rendered again
    cams = tr.scene(cfg.render.scale).cameras
    for c, cam in enumerate(cams):
        png = cv2.imread(str(tmp_path / "images" / cam.name / "0000_model.png"))[..., ::-1]
        assert np.array_equal(png, encode_srgb8(images[c]))
        through = cv2.imread(str(tmp_path / "images" / cam.name / "0000_through_mask.png"))[..., ::-1]
        target = tr.targets(0, cfg.render.scale)[c]
        assert np.array_equal(through, encode_srgb8(through_mask(target, labels[c] >= 0)))
    # another pose is rendered, not taken from the check
    q2 = q.copy()
    q2[tr.V.index["l_arm_abduction"]] += 0.3
    assert tr.loss.renders_of(0, q2) is None
    tr.save_images(tmp_path, FieldResult(0, [float(x) for x in q2], 0.0, {}, 0.0, 0, 0, [], {}))
    assert Renderer.total_renders == n + len(cams)


def test_a_field_lost_at_the_arm_is_recovered_by_the_wide_scan(tiny):
    from mitrack.optimise import bound_around
    from mitrack.track.phases import FieldState, final_score

    cfg = TrackConfig.from_file(Path(__file__).parent / "data" / "tiny-track.toml")
    pelvis = ("pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist")
    arms = ("l_arm_abduction", "r_arm_abduction", "l_forearm_elevation", "r_forearm_elevation")
    tr = Tracker(tiny, cfg, plan=StagePlan((Stage("pelvis", pelvis), Stage("arms", arms))), log=lambda s: None)
    q = tiny.truth(tr.body).q[0]
    j = tr.V.index["l_arm_abduction"]
    bad = q.copy()
    bad[j] -= math.radians(40)
    # the field as the passes left it: started and ended at the wrong arm
    tr.bake(bad)
    lo, hi = bound_around(bad, tr.search, tr.lower, tr.upper)
    state = FieldState(0, 0, [], cfg.seed, bad.copy(), lo, hi)
    q2, score2, check = tr.check_field(state, bad.copy(), final_score(tr, state, bad))
    record = [h for h in state.history if h.get("phase") == "recover"]
    assert len(record) == 1 and record[0]["kept"] and "l_arm_abduction" in record[0]["variables"]
    assert check["recovered"] and not check["lost"], check["reason"]
    assert abs(math.degrees(q2[j] - q[j])) < 8.0
    assert any(h.get("recovery") for h in state.history)  # its passes are marked
    assert np.isfinite(score2)


def test_a_deep_shadow_of_another_colour_is_not_unexplained_body():
    """In a deep cast shadow the light left is indirect and bluish: no longer the plate's
    chromaticity, but far darker than the plate, so not body."""
    plate, target, labels = _scene_images((20, 60, 40, 60), (20, 26, 60, 90))
    target[62:75, 20:80] = (0.03, 0.05, 0.12)  # a third of the plate's brightness, blue
    _, unexplained = mismatch_regions(target, plate, target * 0 + plate, labels, radius_px=2)
    assert not unexplained[62:75].any()
    # a body part as bright as the plate there is unexplained
    target[62:75, 20:80] = (0.5, 0.2, 0.1)
    _, unexplained = mismatch_regions(target, plate, target * 0 + plate, labels, radius_px=2)
    assert unexplained[62:75, 20:80].mean() > 0.5
