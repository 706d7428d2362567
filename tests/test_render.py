"""Renders agree with the cameras' geometry and with the physics of the lamps."""

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from mitrack.body.model import default_body_path, load_body
from mitrack.io.toml import scenes_dir
from mitrack.render.lighting import Spotlight
from mitrack.render.renderer import Renderer, through_mask
from mitrack.render.scene import Scene, load_scene


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path())


@pytest.fixture(scope="module")
def tiny():
    return load_scene(scenes_dir() / "tiny-test.toml")


def test_spheres_land_where_opencv_projects_them(mi):
    """Tiny emissive spheres at known points: blob centroids within 0.5 px of projectPoints."""
    spec = load_scene(scenes_dir() / "synthetic-3view.toml")
    g = np.linspace(-0.9, 0.9, 3)
    points = np.array([[0.5 + x, y, 1.6 + z] for x in g for y in g for z in (-0.9, 0.9)])
    d = {"type": "scene"}
    for i, p in enumerate(points):
        d[f"s{i}"] = {"type": "sphere", "center": p.tolist(), "radius": 0.012,
                      "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}}  # fmt: skip
    scene = mi.load_dict(d)
    integrator = mi.load_dict({"type": "direct"})
    for cam in spec.cameras:
        cam = cam.scaled(0.5)
        sensor = mi.load_dict(cam.mitsuba_sensor(spp=64))
        img = np.array(mi.render(scene, sensor=sensor, integrator=integrator, seed=1))[..., 1]
        lab, n = ndimage.label(img > 0.02)
        cents = np.array(ndimage.center_of_mass(img, lab, range(1, n + 1)))[:, ::-1]  # (u, v)
        uv = cam.project(points)
        inside = (uv[:, 0] > 3) & (uv[:, 0] < cam.size[0] - 4) & (uv[:, 1] > 3) & (uv[:, 1] < cam.size[1] - 4)
        uv = uv[inside]
        assert len(uv) >= 8 and n >= len(uv) - 2  # a few blobs may merge in the top view
        err = np.linalg.norm(cents[None] - uv[:, None], axis=-1).min(1)
        assert np.median(err) < 0.25 and np.percentile(err, 90) < 0.5, (cam.name, err)


def test_labels_and_masks(mi, tiny, body):
    scene = Scene(tiny, body)
    V = body.variables
    scene.set_pose(V.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 90}, display=True))
    r = Renderer(scene)
    lab = r.labels(0)
    assert lab.shape == (90, 120)
    names = scene.mesh.part_names
    seen = {names[k] for k in np.unique(lab[lab >= 0])}
    assert {"head_cranium", "l_hand", "pelvis_hips"} <= seen
    # the left hand is on the image's right in the front view (the body faces the camera)
    hand_u = np.nonzero(lab == names.index("l_hand"))[1].mean()
    assert hand_u > 60
    # hiding the arm segments removes them from the mask
    scene.set_pose(scene.pose, segments=body.segments_for_variables(["pelvis_ap", "l_thigh_elevation"]))
    lab2 = r.labels(0)
    assert names.index("l_hand") not in lab2 and (lab2 >= 0).sum() < (lab >= 0).sum()
    img = r.image(0, spp=4)
    tm = through_mask(img, lab2 >= 0)
    assert np.all(tm[lab2 < 0] == 0) and np.all(tm[lab2 >= 0] == img[lab2 >= 0])


def test_posing_again_in_the_same_pose_rebuilds_nothing(mi, tiny, body):
    """A repeated pose leaves the scene as it is; other segments, a new mesh or an AD
    gradient in between make the next call pose it again."""
    from dataclasses import replace as dc_replace

    scene = Scene(tiny, body)
    V = body.variables
    q = V.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60}, display=True)
    updates = []
    update = scene.params.update
    scene.params.update = lambda *a, **k: (updates.append(1), update(*a, **k))[1]

    def vertices():
        return np.array(scene.params[scene.vertex_key]).reshape(-1, 3)

    scene.set_pose(q)
    assert len(updates) == 1
    scene.set_pose(q.copy())
    assert len(updates) == 1
    legs = body.segments_for_variables(["pelvis_ap", "l_thigh_elevation"])
    scene.set_pose(q, legs)
    scene.set_pose(q, legs)
    assert len(updates) == 2
    scene.set_pose(q)
    posed = vertices()
    assert len(updates) == 3 and np.allclose(posed, scene.world_vertices(q), atol=1e-6)
    scene.set_mesh(dc_replace(scene.mesh, vertices=scene.mesh.vertices * 1.1))
    assert len(updates) == 4 and not np.allclose(vertices(), posed, atol=1e-3)
    scene.set_pose(q)  # the new mesh in the same pose: nothing more to do
    assert len(updates) == 4 and np.allclose(vertices(), scene.world_vertices(q), atol=1e-6)
    scene.set_pose_dr(mi.Float64(q))
    scene.set_pose(q)
    assert len(updates) == 6 and scene.pose is not None


def test_studio_skips_shadow_rays_that_cannot_light_and_renders_the_same(mi, tiny, body, monkeypatch):
    """``lamps`` traces no shadow ray where lamp and viewer are on opposite sides: the
    image equals, bit for bit, one that traces every lamp's shadow ray."""
    import drjit as dr

    from mitrack.render import integrator

    def every_ray(scene, si, bsdf, ctx, active):
        out = mi.Spectrum(0.0)
        for em in scene.emitters():
            if mi.has_flag(em.flags(), mi.EmitterFlags.Delta):
                ds, weight = em.sample_direction(si, mi.Point2f(0.5, 0.5), active)
                lit = active & (ds.pdf > 0)
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
                out += dr.select(lit, bsdf.eval(ctx, si, si.to_local(ds.d), lit) * weight, 0.0)
        return out

    scene = Scene(tiny, body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60, "twist": 40}, display=True))
    r = Renderer(scene)
    skipped = [r.image(c, spp=4, seed=9, integrator="studio") for c in range(len(tiny.cameras))]
    monkeypatch.setattr(integrator, "lamps", every_ray)
    traced = [r.image(c, spp=4, seed=9, integrator="studio") for c in range(len(tiny.cameras))]
    for a, b in zip(skipped, traced):
        assert a.max() > 0.05 and np.array_equal(a, b)


def test_doubling_lamp_power_doubles_lit_pixels(mi, tiny):
    lamp = tiny.lamps[0]
    a = Scene(replace(tiny, ambient=0.0), None)
    b = Scene(replace(tiny, ambient=0.0, lamps=[replace(lamp, power_w=2 * lamp.power_w)]), None)
    ia, ib = Renderer(a).image(0, spp=16, seed=3), Renderer(b).image(0, spp=16, seed=3)
    lit = ia.sum(-1) > 0.05
    assert lit.mean() > 0.1
    ratio = ib[lit].sum() / ia[lit].sum()
    assert ratio == pytest.approx(2.0, rel=0.02)


def test_body_casts_its_shadow_where_computed(mi, tiny, body):
    lamp = Spotlight("over", np.array([0.5, -2.0, 4.0]), np.array([0.0, 0.0, 1.0]), 2000, 3200, 40, 30)
    spec = replace(tiny, lamps=[lamp], ambient=0.01)
    V = body.variables
    q = V.pack({"pelvis_vertical": 1.0}, display=True)
    with_body, empty = Scene(spec, body), Scene(spec, None)
    with_body.set_pose(q)
    from mitrack.body.kinematics import Kinematics

    chest = Kinematics(body).joint_centres(q)[body.segment_index("thorax")] + [0, 0, 0.05]
    t = lamp.position[2] / (lamp.position[2] - chest[2])
    shadow = lamp.position + t * (chest - lamp.position)  # on the floor z = 0
    assert abs(shadow[2]) < 1e-9
    cam = with_body.cameras[0]
    u, v = np.round(cam.project(shadow[None])[0]).astype(int)
    assert 0 <= u < cam.size[0] and 0 <= v < cam.size[1]
    beside = shadow + [0.0, 0.8, 0.0]  # a floor point 0.8 m to the side of the shadow
    lu, lv = np.round(cam.project(beside[None])[0]).astype(int)
    ib, ie = Renderer(with_body).image(0, spp=64, seed=2), Renderer(empty).image(0, spp=64, seed=2)
    patch = (slice(v - 1, v + 2), slice(u - 1, u + 2))
    side = (slice(lv - 1, lv + 2), slice(lu - 1, lu + 2))
    assert ib[patch].mean() < 0.5 * ie[patch].mean()  # shadowed
    assert ib[side].mean() == pytest.approx(ie[side].mean(), rel=0.15)  # not shadowed


def test_studio_integrator_matches_path_tracing_with_less_noise(mi, tiny, body):
    scene = Scene(tiny, body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0}, display=True))
    r = Renderer(scene)
    ref = r.image(0, spp=512, seed=1, integrator="path")
    studio = [r.image(0, spp=4, seed=s, integrator="studio") for s in (1, 2)]
    path = [r.image(0, spp=4, seed=s, integrator="path") for s in (1, 2)]
    # same light where it matters (the studio leaves out interreflections: a few percent)
    assert studio[0].mean() == pytest.approx(ref.mean(), rel=0.1)
    lab = r.labels(0)
    assert studio[0][lab >= 0].mean() == pytest.approx(ref[lab >= 0].mean(), rel=0.15)
    # seed-to-seed noise: only antialiasing is left
    noise_studio = np.abs(studio[0] - studio[1]).mean()
    noise_path = np.abs(path[0] - path[1]).mean()
    assert noise_studio < 0.3 * noise_path


def test_studio_projective_renders_the_studio_image(mi, tiny, body):
    """The AD integrator's primal image is the forward score's (same shading, same noise)."""
    scene = Scene(tiny, body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60}, display=True))
    r = Renderer(scene)
    a = r.image(0, spp=4, seed=3, integrator="studio")
    b = r.image(0, spp=4, seed=3, integrator="studio_projective")
    assert a.mean() > 0.01 and np.array_equal(a, b)


def test_crop_windows_are_windows_of_the_full_image(mi, tiny, body):
    scene = Scene(tiny, body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "twist": 40}, display=True))
    full = Renderer(scene)
    lab, img = full.labels(0), full.image(0, spp=64, seed=1, integrator="studio")
    w, h = scene.cameras[0].size
    boxes = [(10, 5, 40, 32), (w - 40, h - 32, 40, 32), (0, 0, 24, 40)]
    sensors = []
    for box in boxes:
        x, y, cw, ch = box
        r = Renderer(scene, crops=[box, None])
        sl = (slice(y, y + ch), slice(x, x + cw))
        assert np.array_equal(r.labels(0), lab[sl])  # the same rays through the pixel centres
        part = r.image(0, spp=64, seed=1, integrator="studio")
        assert part.shape == (ch, cw, 3)
        assert np.abs(part - img[sl]).mean() < 0.05 * img[sl].mean() + 1e-4  # antialiasing noise only
        sensors.append(r.sensor(0))
    # windows of the same size share one (moved) sensor, so their kernels compile once
    assert sensors[0] is sensors[1] and sensors[2] is not sensors[0]


def test_pixel_samples_estimate_the_image_at_listed_pixels(mi, tiny, body):
    """A pixel list renders what the image shows there (box filter, same integrator), in
    a cropped window too, and the same seed gives the same samples."""
    import drjit as dr

    from mitrack.render.renderer import pixel_means

    scene = Scene(tiny, body)
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60}, display=True))
    w, h = scene.cameras[0].size
    box = (8, 4, w - 16, h - 8)
    r = Renderer(scene, crops=[box, None])
    img = r.image(0, spp=256, seed=1, integrator="studio")
    lab = r.labels(0)
    ys, xs = np.nonzero(np.ones(lab.shape, bool))
    pick = np.flatnonzero((lab.ravel() >= 0) | (np.arange(lab.size) % 7 == 0))  # body and some floor
    X, Y = mi.UInt32(xs[pick].astype(np.uint32)), mi.UInt32(ys[pick].astype(np.uint32))
    samples = r.pixel_samples(0, X, Y, spp=256, seed=5, integrator="studio")
    dr.eval(samples)
    mean = np.array(pixel_means(samples, 256)).T  # (n, 3)
    ref = img[ys[pick], xs[pick]]
    assert mean.shape == ref.shape
    assert np.abs(mean - ref).mean() < 0.03 * ref.mean()  # antialiasing noise only
    on_body = lab.ravel()[pick] >= 0
    assert np.abs(mean[on_body] - ref[on_body]).mean() < 0.05 * ref[on_body].mean()
    again = r.pixel_samples(0, X, Y, spp=4, seed=9, integrator="studio")
    other = r.pixel_samples(0, X, Y, spp=4, seed=9, integrator="studio")
    assert np.array_equal(np.array(again), np.array(other))


def test_a_pixel_list_of_several_cameras_estimates_each_cameras_image(mi, tiny, body):
    """Pixels of two cameras (one cropped) rendered in one list: each camera's part shows
    its own image there, with its own gain, and the list keeps the cameras' order."""
    import drjit as dr

    from mitrack.render.renderer import pixel_means

    scene = Scene(tiny, body)
    scene.gains = scene.gains * np.array([[1.0], [2.5]])  # each camera keeps its own gain
    scene.set_pose(body.variables.pack({"pelvis_vertical": 1.0, "l_arm_abduction": 60}, display=True))
    w, h = scene.cameras[0].size
    r = Renderer(scene, crops=[(8, 4, w - 16, h - 8), None])
    cams, cols, rows, refs = [1, 0], [], [], []
    for c in cams:
        img = r.image(c, spp=256, seed=1, integrator="studio")
        lab = r.labels(c)
        ys, xs = np.nonzero((lab >= 0) | (np.arange(lab.size).reshape(lab.shape) % 5 == 0))
        cols.append(xs)
        rows.append(ys)
        refs.append(img[ys, xs])
    pixels = r.pixel_list(cams, cols, rows)
    assert pixels.cameras == (1, 0) and pixels.counts == tuple(len(x) for x in cols)
    samples = r.list_samples(pixels, spp=256, seed=5, integrator="studio")
    dr.eval(samples)
    mean = np.array(pixel_means(samples, 256)).T
    for s, ref in zip(pixels.slices(), refs):
        assert np.abs(mean[s] - ref).mean() < 0.03 * ref.mean()  # antialiasing noise only
    with pytest.raises(ValueError, match="pixel_list"):
        r.pixel_list([0, 1], [cols[0]], [rows[0]])
