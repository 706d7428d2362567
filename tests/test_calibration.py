"""Camera calibration (issue 5): DLT, back-computation, restricted/full fits, rendering,
triangulation, and the calibrate/reconstruct commands.

Synthetic geometry (:mod:`mitrack.calibration.synthetic`): a 3 m cube-shaped rod frame with 40
markers on its edges, seen from 5 m (15 deg above the horizontal) by a 768x576 camera with
fx = 700 px; the frame fills most of the image.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from mitrack.calibration import dlt as cal
from mitrack.calibration.camera import Camera
from mitrack.calibration.files import read_cameras
from mitrack.calibration.refine import fit_restricted
from mitrack.calibration.synthetic import camera_errors, simulate_control
from mitrack.calibration.triangulate import triangulate
from mitrack.cli import main
from mitrack.io.files import write_table_csv


def _pose_error(cam: Camera, truth: Camera):
    return (np.abs(cam.center - truth.center).max(), np.abs(cam.R - truth.R).max(), abs(cam.fx / truth.fx - 1))


# ---------------------------------------------------------------------------- DLT
def test_dlt_exact_data_recovers_camera():
    X, x, truth = simulate_control(noise_px=0.0, seed=1)
    est = cal.estimate_dlt(X, x)
    assert est and est.rms_px < 1e-6
    # the coefficients follow Abdel-Aziz & Karara: u = (L1 X + L2 Y + L3 Z + L4) / (...)
    L = est.coefficients
    den = X @ L[8:11] + 1
    u, v = (X @ L[0:3] + L[3]) / den, (X @ L[4:7] + L[7]) / den
    np.testing.assert_allclose(np.c_[u, v], x, atol=1e-6)
    back = cal.camera_from_projection(est.P, truth.size, points=X)
    dc, dR, df = _pose_error(back, truth)
    assert dc < 1e-6 and dR < 1e-6 and df < 1e-6
    assert abs(np.linalg.det(back.R) - 1) < 1e-9
    np.testing.assert_allclose(back.matrix, truth.matrix, atol=1e-6)
    # the restricted fit keeps the exact answer
    fit = cal.calibrate_camera(X, x, truth.size, anneal_maxiter=20)
    dc, dR, df = _pose_error(fit.camera, truth)
    assert fit.rms_px < 1e-6 and dc < 1e-6 and dR < 1e-6 and df < 1e-6
    assert fit.camera.extra["dlt"] == pytest.approx(list(L))


def test_dlt_sign_of_P_and_world_origin_behind_camera():
    # translate the world so that the origin lies behind the camera; -P must be chosen
    X, x, truth = simulate_control(noise_px=0.0, seed=2)
    shift = truth.center + 3.0 * (truth.center - X.mean(axis=0))
    moved = Camera.look_at("c", truth.size, truth.fx, truth.center - shift, X.mean(axis=0) - shift)
    est = cal.estimate_dlt(X - shift, moved.project(X - shift))
    assert est
    back = cal.camera_from_projection(est.P, truth.size, points=X - shift)
    assert max(_pose_error(back, moved)) < 1e-6
    # and without points the sign comes from det(M) > 0
    back2 = cal.camera_from_projection(-3.0 * est.P, truth.size)
    assert max(_pose_error(back2, moved)) < 1e-6


def test_restricted_fit_reaches_optimum_of_its_model():
    for seed in range(3):
        X, x, truth = simulate_control(noise_px=0.5, seed=seed)
        fit = cal.calibrate_camera(X, x, truth.size, anneal_maxiter=100, seed=seed)
        ref, _ = fit_restricted(X, x, truth.size, truth, anneal_maxiter=0)
        ref_rms = np.sqrt(np.mean(cal.reprojection_errors(ref, X, x) ** 2))
        assert fit.rms_px <= 1.01 * ref_rms
        assert fit.camera.fx == fit.camera.fy
        assert tuple(fit.camera.matrix[:2, 2]) == (383.5, 287.5)
        assert not fit.at_bounds


def test_restricted_accuracy_over_20_seeds():
    errs = []
    for seed in range(20):
        X, x, truth = simulate_control(noise_px=0.5, seed=seed)
        fit = cal.calibrate_camera(X, x, truth.size, anneal_maxiter=10, seed=seed)
        errs.append(camera_errors(fit.camera, truth))
    med = {k: float(np.median([e[k] for e in errs])) for k in errs[0]}
    assert med["centre_mm"] < 10.0, med
    assert med["focal_pct"] < 0.2, med
    assert med["orientation_deg"] < 0.1, med


def test_full_model_recovers_principal_point_and_distortion():
    X, _, truth = simulate_control(noise_px=0.0, seed=4)
    K = truth.matrix.copy()
    K[:2, 2] += [6.0, -4.0]
    bent = Camera("c", truth.size, K, np.array([-0.08, 0.02, 0, 0]), truth.rotation, truth.translation)
    x = bent.project(X)
    fit = cal.calibrate_camera(X, x, truth.size, model="full", anneal_maxiter=20)
    assert fit.rms_px < 1e-6
    np.testing.assert_allclose(fit.camera.distortions, bent.distortions, atol=1e-6)
    np.testing.assert_allclose(fit.camera.matrix, K, atol=1e-5)
    assert np.abs(fit.camera.center - bent.center).max() < 1e-6


# ---------------------------------------------------------------------------- failures
def test_degenerate_estimates_are_falsy_with_a_reason():
    X, x, truth = simulate_control(noise_px=0.0, seed=5)
    few = cal.calibrate_camera(X[:5], x[:5], truth.size)
    assert not few and "only 5 control points" in few.reason
    flat = X.copy()
    flat[:, 2] = 1.0
    plane = cal.calibrate_camera(flat, truth.project(flat), truth.size)
    assert not plane and "coplanar" in plane.reason
    mirrored = x.copy()
    mirrored[:, 1] = truth.size[1] - 1 - mirrored[:, 1]  # v measured upward, not declared
    bad = cal.calibrate_camera(X, mirrored, truth.size)
    assert not bad and "mirrored" in bad.reason and "--v-up" in bad.reason
    assert repr(bad).startswith("FailedEstimation(")
    x_nan = x.copy()
    x_nan[3, 0] = np.nan
    with pytest.raises(ValueError, match=r"calibrate_camera\(\): point 3 is not finite"):
        cal.calibrate_camera(X, x_nan, truth.size)
    with pytest.raises(ValueError, match=r"model 'affine' not in"):
        cal.calibrate_camera(X, x, truth.size, model="affine")


# ---------------------------------------------------------------------------- rendering
def _sphere_image_centre(cam: Camera, centre, radius):
    """Pixel centre of the ellipse a sphere projects to (not the projected centre)."""
    c = cam.R @ centre + cam.translation
    Q = np.outer(c, c) - (c @ c - radius**2) * np.eye(3)  # image cone x^T Q x = 0
    e = -np.linalg.solve(Q[:2, :2], Q[:2, 2])  # ellipse centre, normalised coordinates
    return (cam.matrix @ np.r_[e, 1.0])[:2]


def test_calibrated_camera_renders_at_projected_points(mi):
    X, x, truth = simulate_control(noise_px=0.5, seed=3)
    fit = cal.calibrate_camera(X, x, truth.size, anneal_maxiter=50)
    cam = fit.camera.scaled(0.5)
    uv = cam.project(X)
    dist = np.linalg.norm(uv[:, None] - uv[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    chosen = np.flatnonzero(dist.min(axis=1) > 20)  # blobs that cannot touch a window
    assert len(chosen) >= 10
    radius = 0.03  # projects to 2-3 px at half size
    scene = {"type": "scene", "integrator": {"type": "direct"}, "sensor": cam.mitsuba_sensor(spp=64)}
    for i in chosen:
        scene[f"marker{i}"] = {
            "type": "sphere",
            "center": X[i].tolist(),
            "radius": radius,
            "emitter": {"type": "area", "radiance": 1.0},
        }
    img = np.array(mi.render(mi.load_dict(scene)))[..., 0]
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    worst = 0.0
    for i in chosen:
        window = (np.abs(xx - uv[i, 0]) <= 7) & (np.abs(yy - uv[i, 1]) <= 7)
        w = img * window
        centroid = np.array([(w * xx).sum(), (w * yy).sum()]) / w.sum()
        ellipse = _sphere_image_centre(cam, X[i], radius)
        assert np.linalg.norm(ellipse - uv[i]) < 0.05  # the ellipse bias is small here
        assert np.linalg.norm(centroid - uv[i]) < 0.3
        assert np.linalg.norm(centroid - ellipse) < 0.3
        worst = max(worst, np.linalg.norm(centroid - uv[i]))
    print(f"largest render offset {worst:.3f} px over {len(chosen)} markers")


# ---------------------------------------------------------------------------- triangulation
def _rig(n_views):
    X, _, c1 = simulate_control(noise_px=0.0, seed=6, azimuth_deg=35)
    cams = [c1]
    for az in (-55, 125)[: n_views - 1]:
        cams.append(simulate_control(noise_px=0.0, seed=6, azimuth_deg=az)[2])
    return [
        Camera(f"cam{i + 1}", c.size, c.matrix, c.distortions, c.rotation, c.translation) for i, c in enumerate(cams)
    ]


def _predicted_rms(cams, X, sigma):
    """First-order 3D RMS error: sqrt(mean trace(sigma^2 (J^T J)^-1)), J = d(pixels)/dX."""
    traces = []
    for p in X:
        J = np.vstack(
            [np.array([(c.project(p + h)[0] - c.project(p - h)[0]) / 2e-6 for h in np.eye(3) * 1e-6]).T for c in cams]
        )
        traces.append(np.trace(np.linalg.inv(J.T @ J)) * sigma**2)
    return float(np.sqrt(np.mean(traces)))


@pytest.mark.parametrize("n_views", [2, 3])
def test_triangulation_error_matches_first_order_prediction(n_views):
    cams = _rig(n_views)
    rng = np.random.default_rng(7)
    X = rng.uniform([-1.2, -1.2, 0.2], [1.2, 1.2, 2.6], (300, 3))
    exact = triangulate(cams, np.stack([c.project(X) for c in cams]))
    assert np.abs(exact.points - X).max() < 1e-9 and exact.residual_px.max() < 1e-6
    sigma = 0.5
    uv = np.stack([c.project(X) + rng.normal(0, sigma, (len(X), 2)) for c in cams])
    tri = triangulate(cams, uv)
    rms = float(np.sqrt(np.mean(np.sum((tri.points - X) ** 2, axis=1))))
    predicted = _predicted_rms(cams, X[:60], sigma)
    # the RMS over 300 points scatters by about 4 % (anisotropic chi-square); +-15 % leaves
    # room for that and for the first-order approximation
    assert 0.85 * predicted < rms < 1.15 * predicted, (rms, predicted)
    assert predicted < (0.0065 if n_views == 2 else 0.005)  # metres, this rig
    assert (tri.n_views == n_views).all() and not any(tri.reasons)


def test_triangulation_undistorts_and_reports_unseen_points():
    cams = _rig(2)
    cams[1] = Camera(
        "cam2", cams[1].size, cams[1].matrix, np.array([-0.1, 0.03, 0.001, 0]), cams[1].rotation, cams[1].translation
    )
    X = np.array([[0.1, 0.2, 1.0], [0.5, -0.3, 2.0], [0.0, 0.0, 1.5]])
    uv = np.stack([c.project(X) for c in cams])
    uv[1, 2] = np.nan
    tri = triangulate(cams, uv)
    np.testing.assert_allclose(tri.points[:2], X[:2], atol=1e-7)
    assert np.isnan(tri.points[2]).all() and "seen in 1 view" in tri.reasons[2]
    assert tri.n_views.tolist() == [2, 2, 1]


# ---------------------------------------------------------------------------- commands
def _write_rig_csvs(tmp_path, n_views=2, noise=0.3, frames=False):
    cams = _rig(n_views)
    X, _, _ = simulate_control(noise_px=0.0, seed=6)
    names = [f"m{i}" for i in range(len(X))]
    rng = np.random.default_rng(8)
    write_table_csv(
        tmp_path / "control.csv", ["name", "x", "y", "z"], [[n, *map(float, p)] for n, p in zip(names, X, strict=True)]
    )
    args = []
    for c in cams:
        uv = c.project(X) + rng.normal(0, noise, (len(X), 2))
        inside = ((uv >= 0) & (uv <= [767, 575])).all(axis=1)
        rows = [[n, *map(float, p)] for n, p, ok in zip(names, uv, inside, strict=True) if ok]
        header = ["name", "u", "v"]
        if frames:
            header, rows = ["frame"] + header, [[f] + r for f in (0, 1) for r in rows]
        write_table_csv(tmp_path / f"{c.name}.csv", header, rows)
        args += ["--image", f"{c.name}={tmp_path / f'{c.name}.csv'}"]
    return cams, X, names, args


def test_calibrate_and_reconstruct_commands(tmp_path, capsys):
    cams, X, names, images = _write_rig_csvs(tmp_path, n_views=3)
    out = tmp_path / "Calib.toml"
    assert (
        main(
            [
                "calibrate",
                "--control",
                str(tmp_path / "control.csv"),
                *images,
                "--size",
                "768x576",
                "--out",
                str(out),
                "--anneal-maxiter",
                "20",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "camera cam2" in text and "worst point" in text and "reprojection RMS" in text
    got = read_cameras(out)
    assert [c.name for c in got] == ["cam1", "cam2", "cam3"]
    for c, truth in zip(got, cams, strict=True):
        assert len(c.extra["dlt"]) == 11 and 0.2 < c.extra["reprojection_rms_px"] < 0.6
        assert np.linalg.norm(c.center - truth.center) < 0.03 and c.fisheye is False
    # reconstruct the markers with the calibrated cameras, two frames
    _, _, _, images = _write_rig_csvs(tmp_path, n_views=3, frames=True)
    p3d = tmp_path / "points3d.csv"
    assert main(["reconstruct", "--cameras", str(out), *images, "--out", str(p3d)]) == 0
    lines = p3d.read_text().splitlines()
    assert lines[0] == "frame,name,x,y,z,residual_px,n_views"
    rows = [r.split(",") for r in lines[1:]]
    assert {r[0] for r in rows} == {"0", "1"}
    errs = [np.linalg.norm(np.array(r[2:5], float) - X[names.index(r[1])]) for r in rows]
    assert np.median(errs) < 0.01  # metres: 0.3 px noise and the calibration's own errors


def test_calibrate_v_up_gives_the_same_camera(tmp_path, capsys):
    _, X, names, images = _write_rig_csvs(tmp_path, n_views=1, noise=0.0)
    path = Path(images[1].split("=", 1)[1])
    lines = path.read_text().splitlines()
    flipped = [lines[0]] + [f"{n},{u},{575 - float(v)!r}" for n, u, v in (r.split(",") for r in lines[1:])]
    (tmp_path / "up.csv").write_text("\n".join(flipped) + "\n")
    common = ["calibrate", "--control", str(tmp_path / "control.csv"), "--size", "768x576", "--anneal-maxiter", "0"]
    assert main([*common, *images, "--out", str(tmp_path / "a.toml")]) == 0
    assert main([*common, "--image", f"cam1={tmp_path / 'up.csv'}", "--v-up", "--out", str(tmp_path / "b.toml")]) == 0
    a, b = read_cameras(tmp_path / "a.toml")[0], read_cameras(tmp_path / "b.toml")[0]
    assert np.abs(a.center - b.center).max() < 1e-6
    assert (
        main([*common, "--image", f"cam1={tmp_path / 'up.csv'}", "--out", str(tmp_path / "c.toml")]) == 2
    )  # forgot --v-up: mirrored
    assert "--v-up" in capsys.readouterr().err


def _cli_error(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize(
    "edit, pattern",
    [
        ("few", r"cam1.csv: camera 'cam1': calibration failed: only 5 control points"),
        ("coplanar", r"calibration failed: control points are coplanar"),
        ("dup_control", r"control.csv: line 3: point 'm0' appears twice"),
        ("dup_image", r"cam1.csv: line 3: point 'm0' appears twice"),
        ("unmatched", r"cam1.csv: point 'nosuch' is not in the control file"),
        ("nan", r"cam1.csv: line 2: point 'm0': u: must be a finite number, got 'nan'"),
        ("header", r"cam1.csv: header: expected columns name,u,v, got name,x,v"),
    ],
)
def test_calibrate_bad_input(tmp_path, capsys, edit, pattern):
    _, X, names, images = _write_rig_csvs(tmp_path, n_views=1, noise=0.0)
    control, points = tmp_path / "control.csv", tmp_path / "cam1.csv"
    c_lines, p_lines = control.read_text().splitlines(), points.read_text().splitlines()
    if edit == "few":
        p_lines = p_lines[:6]
    elif edit == "coplanar":
        cam = _rig(1)[0]
        flat = X.copy()
        flat[:, 2] = 1.5
        uv = cam.project(flat)
        c_lines = ["name,x,y,z"] + [f"{n},{float(p[0])},{float(p[1])},1.5" for n, p in zip(names, flat, strict=True)]
        p_lines = ["name,u,v"] + [
            f"{n},{float(q[0])},{float(q[1])}"
            for n, q in zip(names, uv, strict=True)
            if 0 <= q[0] <= 767 and 0 <= q[1] <= 575
        ]
    elif edit == "dup_control":
        c_lines.insert(2, c_lines[1])
    elif edit == "dup_image":
        p_lines.insert(2, p_lines[1])
    elif edit == "unmatched":
        p_lines.append("nosuch,10,10")
    elif edit == "nan":
        p_lines[1] = "m0,nan,3"
    elif edit == "header":
        p_lines[0] = "name,x,v"
    control.write_text("\n".join(c_lines) + "\n")
    points.write_text("\n".join(p_lines) + "\n")
    err = _cli_error(
        capsys,
        ["calibrate", "--control", str(control), *images, "--size", "768x576", "--out", str(tmp_path / "o.toml")],
    )
    assert re.search(pattern, err), err
    assert not (tmp_path / "o.toml").exists()


def test_reconstruct_bad_input(tmp_path, capsys):
    _, _, _, images = _write_rig_csvs(tmp_path, n_views=2)
    bad = tmp_path / "bad.toml"
    bad.write_text("[cam1]\nname = 'cam1\n")
    err = _cli_error(capsys, ["reconstruct", "--cameras", str(bad), *images, "--out", str(tmp_path / "p.csv")])
    assert "bad.toml: malformed TOML" in err
    _cli_error(
        capsys,
        [
            "calibrate",
            "--control",
            str(tmp_path / "control.csv"),
            *images,
            "--size",
            "768",
            "--out",
            str(tmp_path / "o.toml"),
        ],
    )
    assert (
        main(
            [
                "calibrate",
                "--control",
                str(tmp_path / "control.csv"),
                *images,
                "--size",
                "768x576",
                "--out",
                str(tmp_path / "Calib.toml"),
                "--anneal-maxiter",
                "0",
            ]
        )
        == 0
    )
    capsys.readouterr()
    err = _cli_error(
        capsys,
        [
            "reconstruct",
            "--cameras",
            str(tmp_path / "Calib.toml"),
            "--image",
            f"cam9={tmp_path / 'cam1.csv'}",
            *images[2:],
            "--out",
            str(tmp_path / "p.csv"),
        ],
    )
    assert "no camera 'cam9'" in err
