"""mitrack.body.derive (``tools/derive_body.py``): the shipped bodies are its output; the
outline fit matches outlines."""

from pathlib import Path

import numpy as np
import pytest

from mitrack.body.derive import write_bodies
from mitrack.body.stadium import StadiumProfile, fit_chain, volume_chain

ROOT = Path(__file__).resolve().parent.parent


def test_shipped_bodies_are_the_tools_output(tmp_path, monkeypatch):
    pytest.importorskip("yeadon")
    monkeypatch.chdir(ROOT)  # the header records the measurement path as given
    write_bodies(Path("mitrack/scenes/bodies/measurements/reference-male.toml"), tmp_path / "reference-male.toml")
    for name in ("reference-male.toml", "reference-male-smooth.toml"):
        assert (tmp_path / name).read_bytes() == (ROOT / "mitrack" / "scenes" / "bodies" / name).read_bytes(), (
            f"scenes/bodies/{name} differs from mitrack.body.derive's output: re-run the tool"
        )


def _outline(shapes, s, theta):
    """Union outline (m) of coaxial ellipsoids ``(mid, a, b, c)`` at ``s`` in direction ``theta``."""
    out = np.zeros_like(s)
    for mid, a, b, c in shapes:
        along = np.sqrt(np.clip(1 - ((s - mid) / c) ** 2, 0, None))
        out = np.maximum(out, along * np.hypot(a * np.cos(theta), b * np.sin(theta)))
    return out


def test_outline_fit_follows_a_tapered_limb():
    # A limb 0.6 m long whose stadium section tapers from 60 x 50 mm to 30 x 30 mm half-extents.
    prof = StadiumProfile([(0.0, 0.060, 0.050), (0.6, 0.030, 0.030)])
    stretches = [(0.0, 0.2), (0.2, 0.4), (0.4, 0.6)]
    fitted = fit_chain(prof, stretches, 0.0, 0.6)
    volume = volume_chain([(prof, s0, s1, 1.3) for s0, s1 in stretches])
    s = np.linspace(0.06, 0.54, 200)  # away from the flat ends, which no ellipsoid can follow
    hx, hy = prof.at(s)
    for theta, truth in ((0.0, hx), (np.pi / 2, hy)):
        err_fit = _outline(fitted, s, theta) - truth
        err_vol = _outline(volume, s, theta) - truth
        rms_fit, rms_vol = np.sqrt(np.mean(err_fit**2)), np.sqrt(np.mean(err_vol**2))
        assert rms_fit < 0.0045  # m (measured 4.0 mm; volume matching 5.3 mm)
        assert rms_fit < 0.8 * rms_vol
    # nothing beyond the limb's ends
    beyond = np.r_[np.linspace(-0.04, -0.01, 5), np.linspace(0.61, 0.64, 5)]
    assert _outline(fitted, beyond, 0.0).max() < 0.02


def test_volume_chain_keeps_each_stretchs_volume():
    prof = StadiumProfile([(0.0, 0.05, 0.05), (0.4, 0.05, 0.05)])  # a cylinder of radius 50 mm
    ((mid, a, b, c),) = volume_chain([(prof, 0.0, 0.4, 1.0)])
    assert mid == pytest.approx(0.2) and c == pytest.approx(0.2)
    assert 4 / 3 * np.pi * a * b * c == pytest.approx(np.pi * 0.05**2 * 0.4, rel=1e-3)
    assert a == pytest.approx(b)
