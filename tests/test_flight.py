"""mitrack.track.flight: start estimates and the fitted parabola of an airborne mass centre."""

import numpy as np
import pytest

from mitrack.body.kinematics import Kinematics
from mitrack.body.model import default_body_path, load_body
from mitrack.data.motion import generate
from mitrack.data.presets import preset
from mitrack.track.flight import G, extrapolate_flight, fit_flight


@pytest.fixture(scope="module")
def body():
    return load_body(default_body_path())


def test_flight_extrapolation_puts_the_mass_centre_on_the_parabola(body):
    motion = generate(preset("half-twist"), body)  # mass centre on an exact parabola
    kin = Kinematics(body)
    dt = motion.times[1] - motion.times[0]
    translations = [body.variables.index[n] for n in ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")]
    for k in (2, 5, 9):
        q = extrapolate_flight(kin, motion.q[k - 2], motion.q[k - 1], dt, translations)
        np.testing.assert_allclose(kin.mass_centre(q), motion.com[k], atol=1e-9)
        # the angles are extrapolated linearly, as without gravity
        linear = 2 * motion.q[k - 1] - motion.q[k - 2]
        np.testing.assert_allclose(q[3:], linear[3:], atol=1e-12)
    for k in (8, 9, 10):  # the angles change (nearly) linearly here: the pelvis is right too
        q = extrapolate_flight(kin, motion.q[k - 2], motion.q[k - 1], dt, translations)
        np.testing.assert_allclose(q[translations], motion.q[k, translations], atol=1e-4)  # 0.1 mm
        linear = 2 * motion.q[k - 1] - motion.q[k - 2]  # g dt^2 = 53 mm too high
        assert linear[translations[2]] - motion.q[k, translations[2]] > 0.04
    with pytest.raises(ValueError, match="'somersault' is not a translation"):
        extrapolate_flight(kin, motion.q[0], motion.q[1], dt, [body.variables.index["somersault"]])


def test_fit_flight_removes_random_position_errors_and_keeps_the_angles(body, rng):
    motion = generate(preset("half-twist"), body)
    kin = Kinematics(body)
    translations = [body.variables.index[n] for n in ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")]
    # exact flight: the fit changes nothing and its residuals vanish
    same, resid = fit_flight(kin, motion.q, motion.times, translations)
    np.testing.assert_allclose(same, motion.q, atol=1e-9)
    assert resid.max() < 1e-9
    # random 5 mm errors of the tracked pelvis plus a common -3 mm bias in height: the fit
    # keeps sqrt(2 / F) of the random part (2 parameters per axis fitted to F fields)
    F, sigma, bias = len(motion.q), 0.005, np.array([0.0, 0.0, -0.003])
    errors, resids = [], []
    for _ in range(40):
        tracked = motion.q.copy()
        tracked[:, translations] += rng.normal(0.0, sigma, (F, 3)) + bias
        fitted, resid = fit_flight(kin, tracked, motion.times, translations)
        errors.append(fitted[:, translations] - motion.q[:, translations])
        resids.append(resid)
        np.testing.assert_array_equal(fitted[:, 3:], tracked[:, 3:])  # angles untouched
    errors = np.array(errors)
    random_rms = np.sqrt(np.mean((errors - bias) ** 2, axis=(0, 1)))
    np.testing.assert_allclose(random_rms, sigma * np.sqrt(2 / F), rtol=0.25)
    np.testing.assert_allclose(errors.mean(axis=(0, 1)), bias, atol=0.001)  # the bias stays
    np.testing.assert_allclose(np.mean(resids, axis=0), sigma * np.sqrt(1 - 2 / F), rtol=0.2)
    # the fitted mass centres are on a parabola with g
    com = np.array([kin.mass_centre(q) for q in fitted])
    t = motion.times
    assert np.polyfit(t, com[:, 2], 2)[0] == pytest.approx(-G / 2, rel=1e-6)
    with pytest.raises(ValueError, match="F >= 3"):
        fit_flight(kin, tracked[:2], t[:2], translations)
