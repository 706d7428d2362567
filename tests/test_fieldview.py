"""Projected-ellipsoid label maps and the part-colour silhouettes of a field's view."""

import numpy as np
import pytest

from mitrack.body import default_body_path, load_body
from mitrack.config import scenes_dir
from mitrack.fieldview import FieldView
from mitrack.raster import EllipsoidRaster
from mitrack.render import Renderer
from mitrack.scene import Scene, load_scene

POSE = {"pelvis_vertical": 1.1, "pelvis_ap": 0.05, "somersault": 20, "twist": 30,
        "l_arm_abduction": 100, "r_arm_abduction": 60, "l_thigh_elevation": 30}  # fmt: skip


def _below(body, names):
    """Segments moved by the variables ``names`` and everything distal to them."""
    roots = {body.segment_index(body.variables[n].segment) for n in names}
    return [i for i in range(len(body.segments)) if {i, *body.ancestors(i)} & roots]


@pytest.fixture(scope="module")
def setup(mi):
    body = load_body(default_body_path())
    spec = load_scene(scenes_dir() / "tiny-test.toml")
    return body, spec, Scene(spec, body, scale=1.0)


def test_projected_outline_bounds_the_projected_surface(setup):
    body, spec, scene = setup
    q = body.variables.pack(POSE, display=True)
    raster = EllipsoidRaster(scene)
    Rs, cs = scene.kin.ellipsoid_transforms(q)
    u = np.random.default_rng(1).normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for c, cam in enumerate(scene.cameras):
        centre, axes, angle, depth = raster.ellipses(q, c)
        for k in (0, 10, 25):  # hips, upper arm, thigh
            pts = cs[k] + (u * body.ellipsoids[k].semi_axes) @ Rs[k].T
            uv = cam.project(pts, distort=False) - centre[k]
            t = np.radians(angle[k])
            x = uv @ np.array([np.cos(t), np.sin(t)]) / axes[k, 0]
            y = uv @ np.array([-np.sin(t), np.cos(t)]) / axes[k, 1]
            r = np.hypot(x, y)  # 1 on the outline
            assert r.max() == pytest.approx(1.0, abs=0.01) and depth[k] > 0


def test_raster_labels_agree_with_ray_traced_labels(setup):
    body, spec, scene = setup
    q = body.variables.pack(POSE, display=True)
    scene.set_pose(q)
    traced = Renderer(scene)
    raster = EllipsoidRaster(scene)
    for c in range(len(scene.cameras)):
        a, b = traced.labels(c), raster.labels(q, c)
        iou = ((a >= 0) & (b >= 0)).sum() / ((a >= 0) | (b >= 0)).sum()
        both = (a >= 0) & (b >= 0)
        seg = np.array([e.segment for e in body.ellipsoids])
        assert iou > 0.85 and (seg[a[both]] == seg[b[both]]).mean() > 0.85, (c, iou)
    arm = _below(body, ["l_arm_abduction"])  # the left arm's segments
    hidden = raster.labels(q, 0, segments=[i for i in range(len(body.segments)) if i not in arm])
    assert not np.isin(np.flatnonzero(np.isin(seg, arm)), hidden).any()
    assert np.isin(np.flatnonzero(np.isin(seg, arm)), raster.labels(q, 0)).any()


def test_part_silhouette_is_lowest_at_the_true_pose_with_a_wide_basin(setup):
    body, spec, scene = setup
    V = body.variables
    q_true = V.pack(POSE, display=True)
    empty = Renderer(Scene(spec, None, scale=1.0))
    plates = [empty.image(c, spp=32, seed=3) for c in range(len(spec.cameras))]
    scene.set_pose(q_true)
    r = Renderer(scene)
    targets = [r.image(c, spp=32, seed=4, integrator="studio") for c in range(len(spec.cameras))]
    q_start = V.pack({**POSE, "l_arm_abduction": 60, "twist": 10}, display=True)
    view = FieldView(scene, targets, plates, q_start, margin_m=0.3)
    part_class, segment_classes, target_classes = view.part_classes()
    assert len(set(part_class.tolist())) == 3  # torso, skin (arms, head), legs
    f = view.part_silhouette()
    best = f(q_true)
    i_arm, i_twist, i_z = V.indices(["l_arm_abduction", "twist", "pelvis_vertical"])
    for i, offsets in ((i_arm, np.radians([-40, -20, 20, 40])), (i_twist, np.radians([-30, -15, 15, 30])),
                       (i_z, [-0.08, -0.04, 0.04, 0.08])):  # fmt: skip
        vals = [f(np.where(np.arange(len(q_true)) == i, q_true + d, q_true)) for d in offsets]
        assert min(vals) > best and vals[0] > vals[1] and vals[3] > vals[2], (V.variables[i].name, best, vals)
    # with only the torso drawn, the skin class (head + arms) is one-sided: arms cost nothing
    limbs = _below(body, ["l_arm_abduction", "r_arm_abduction", "l_thigh_elevation", "r_thigh_elevation"])
    torso = [i for i in range(len(body.segments)) if i not in limbs]
    g = view.part_silhouette(torso)
    assert g(q_true) < g(np.where(np.arange(len(q_true)) == i_z, q_true + 0.05, q_true))
