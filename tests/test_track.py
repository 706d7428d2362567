"""The tracker end to end on a tiny synthetic case, resume after a kill, and its parts."""

import csv
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mitrack.cli import main
from mitrack.data.dataset import Dataset
from mitrack.data.stages import StagePlan
from mitrack.io.toml import InputError
from mitrack.report.evaluate import evaluate, table
from mitrack.track.config import StartSettings
from mitrack.track.run import TrackConfig, Tracker, failure_flags, track

#: Three fields of a slow drift with a twist, inside the tiny-test cameras.
MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
2,0.04,1.06,0.06,0.02,12,6,80,80
"""
PELVIS = ["pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist"]
#: A cheap tracking config for the tiny scene (shared with tests/test_install.py).
CONFIG = (Path(__file__).parent / "data" / "tiny-track.toml").read_text()


@pytest.fixture(scope="module")
def data(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("track")
    (root / "motion.csv").write_text(MOTION)
    (root / "track.toml").write_text(CONFIG)
    rc = main(["synth", "--motion", str(root / "motion.csv"), "--scene", "scenes/tiny-test.toml",
               "--out", str(root / "ds"), "--spp", "32", "--no-progress"])  # fmt: skip
    assert rc == 0
    return root


def _config(root):
    cfg = TrackConfig.from_file(root / "track.toml")
    return cfg


@pytest.mark.slow
def test_end_to_end_tracks_pelvis_within_bounds(data):
    ds = Dataset.load(data / "ds")
    rc = main(["track", str(data / "ds"), "--out", str(data / "run"), "--config", str(data / "track.toml"),
               "--no-progress"])  # fmt: skip
    assert rc == 0
    res = evaluate(data / "run", data / "ds" / "truth.csv")
    assert res["frames"] == 3 and set(res["variables"]) == set(PELVIS)
    v = res["variables"]
    # 120x90 views at 4.5 m (1 px = 2.5 cm): centimetre-level position, few-degree angles
    for name in ("pelvis_ap", "pelvis_lateral", "pelvis_vertical"):
        assert v[name]["rms_error"] < 25.0, (name, v[name])  # mm
    for name in ("somersault", "tilt", "twist"):
        assert v[name]["rms_error"] < 6.0, (name, v[name])  # deg
    rows = list(csv.DictReader(open(data / "run" / "track.csv")))
    assert len(rows) == 3 and all(float(r["pelvis_vertical_se_m"]) >= 0 for r in rows)
    assert ds.n_frames == 3


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_result(data, tmp_path):
    ref = tmp_path / "ref"
    cfg = _config(data)
    ds = Dataset.load(data / "ds")
    plan = StagePlan.from_tables(
        __import__("mitrack.io.toml", fromlist=["Table"])
        .Table(__import__("tomllib").loads(CONFIG), "cfg")
        .subs("stage"),
        ds.load_body(),
    )
    track(ds, ref, cfg, plan=plan, progress=False)
    run = tmp_path / "killed"
    cmd = [sys.executable, "-m", "mitrack.cli", "track", str(data / "ds"), "--out", str(run),
           "--config", str(data / "track.toml"), "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline:  # kill as soon as the first field is checkpointed
        if (run / "track.csv").exists() and len((run / "track.csv").read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len((run / "track.csv").read_text().splitlines()) - 1
    assert 1 <= done < 3
    with pytest.raises(InputError, match="a run exists in this folder"):
        track(ds, run, cfg, plan=plan, progress=False)
    track(ds, run, cfg, plan=plan, resume=True, progress=False)
    assert (run / "track.csv").read_text() == (ref / "track.csv").read_text()


def test_resume_refuses_a_dataset_whose_files_changed(data, tmp_path):
    """A run records a content hash of every input; ``--resume`` over a dataset replaced at
    the same path refuses at the first changed file, naming it, and leaves the run alone."""
    import shutil

    ds_dir = tmp_path / "ds"
    shutil.copytree(data / "ds", ds_dir)
    cfg = _config(data)
    run = tmp_path / "run"
    track(Dataset.load(ds_dir), run, cfg, progress=False, stop_after=1)
    before = (run / "track.csv").read_bytes()
    ds = Dataset.load(ds_dir)
    image = ds.image_path(int(ds.frames[1]), ds.cameras[0])
    shutil.copyfile(ds.image_path(int(ds.frames[0]), ds.cameras[0]), image)  # another render, same path
    with pytest.raises(InputError, match=f"--resume refused: image {image.resolve()} changed"):
        track(Dataset.load(ds_dir), run, cfg, resume=True, progress=False)
    assert (run / "track.csv").read_bytes() == before
    with open(ds_dir / "truth.csv", "a") as f:
        f.write("\n")
    with pytest.raises(InputError, match="--resume refused: truth .*truth.csv changed"):
        track(Dataset.load(ds_dir), run, cfg, resume=True, progress=False)


def test_resume_with_nothing_to_resume_says_so_and_starts(data, tmp_path, monkeypatch, capsys):
    import mitrack.track.run

    calls = []
    monkeypatch.setattr(mitrack.track.run, "track", lambda *a, **k: calls.append(k["resume"]) or [])
    out = tmp_path / "new"
    assert main(["track", str(data / "ds"), "--out", str(out), "--resume", "--no-progress"]) == 0
    assert calls == [True]
    assert f"nothing to resume in {out}: starting a new run" in capsys.readouterr().err


def test_fd_variables_take_finite_differences_beside_ad(data):
    """Variables named in ``fd_variables`` get central differences of the forward score;
    the others keep the AD gradient; an unknown name is an input error."""
    from mitrack.track.config import FiniteDifferenceSettings

    cfg = TrackConfig(fd=FiniteDifferenceSettings(variables=("pelvis_vertical",)))
    tr = Tracker(Dataset.load(data / "ds"), cfg, log=lambda *a: None)
    idx = tr.V.indices(PELVIS)

    class Fake:  # AD says 7 for every variable; the forward score is a known quadratic
        def gradient_ad(self, q, sub, seed, spp):
            return 0.0, np.full(len(sub), 7.0)

        def value(self, q, seed):
            return float(3.0 * q[tr.V.index["pelvis_vertical"]] ** 2)

    q = np.zeros(len(tr.V.variables))
    q[tr.V.index["pelvis_vertical"]] = 0.5
    _, g = tr.passes.gradient(Fake(), Fake().value, True)(q, idx, 0)
    k = PELVIS.index("pelvis_vertical")
    assert g[k] == pytest.approx(3.0)  # d(3 z^2)/dz at 0.5, central differences
    assert np.all(np.delete(g, k) == 7.0)
    # at the coarse scale (no cast shadows in its windows) AD for every variable
    _, g = tr.passes.gradient(Fake(), Fake().value, True, fine=False)(q, idx, 0)
    assert np.all(g == 7.0)
    bad = TrackConfig(fd=FiniteDifferenceSettings(variables=("pelvis_heigth",)))
    with pytest.raises(InputError, match="track.fd.variables: unknown pose variable 'pelvis_heigth'"):
        Tracker(Dataset.load(data / "ds"), bad, log=lambda *a: None)


def test_coarse_gradients_take_their_own_samples_per_pixel(data):
    """``coarse.ad_spp`` sets the AD samples of the coarse passes' gradients (0:
    ``render.ad_spp``); the final scale's keep ``render.ad_spp``."""
    from mitrack.track.config import CoarseSettings, FiniteDifferenceSettings, RenderSettings

    asked = []

    class Fake:
        def gradient_ad(self, q, sub, seed, spp):
            asked.append(spp)
            return 0.0, np.ones(len(sub))

        def value(self, q, seed):
            return 0.0

    for coarse, expect in [(0, 4), (16, 16)]:
        cfg = TrackConfig(render=RenderSettings(ad_spp=4), coarse=CoarseSettings(ad_spp=coarse),
                          fd=FiniteDifferenceSettings(variables=()))  # fmt: skip
        tr = Tracker(Dataset.load(data / "ds"), cfg, log=lambda *a: None)
        q, idx = np.zeros(len(tr.V.variables)), tr.V.indices(PELVIS)
        asked.clear()
        tr.passes.gradient(Fake(), Fake().value, True, fine=False)(q, idx, 0)
        tr.passes.gradient(Fake(), Fake().value, True, fine=True)(q, idx, 0)
        assert asked == [expect, 4]


def test_a_coarse_pass_ending_far_above_the_last_fields_is_tried_again_from_the_other_candidates():
    """``checks.coarse_retry``: where the coarse pass's end score is over ``coarse_retry`` times
    the median of the last three fields', the pass runs again from pass 0's other candidates
    (the last first, the one it started from skipped) until an end is back within that
    bound; the lowest end is kept, and marked in the history."""
    from types import SimpleNamespace

    from mitrack.track.checks import CoarseChecks, coarse_reference
    from mitrack.track.config import CheckSettings, JointPass
    from mitrack.track.phases import FieldState

    def field(*scores):  # a finished field whose coarse pass (and retries) ended at ``scores``
        recs = [{"pass": 1, "stage": "all" if k == 0 else "retry", "score": v} for k, v in enumerate(scores)]
        last = {"pass": 2, "stage": "all", "score": 9.0}
        return SimpleNamespace(history=[{"pass": 0, "stage": "start"}, *recs, last])

    previous = [field(1.0), field(1.4, 1.1), field(0.9), field(1.2)]
    assert coarse_reference(previous) == pytest.approx(1.1)  # median of 1.1, 0.9, 1.2
    assert coarse_reference([]) is None

    class Runner:  # a coarse pass that ends where ``ends`` says for each start
        def __init__(self, ends):
            self.ends, self.starts, self.hinvs = ends, [], []

        def run(self, state, obj, q, plan, seed, stage="all", **extra):
            self.starts.append(int(q[0]))
            self.hinvs.append(state.hinv)
            state.hinv = f"from {int(q[0])}"
            state.history.append({"pass": plan.number, "stage": stage, **extra, "score": self.ends[int(q[0])]})
            return q + 100

    cands = [np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([2.0, 0.0])]
    config = TrackConfig(checks=CheckSettings(coarse_retry=1.12))

    def retry(ends, score):  # the pass entered at candidate 1 and ended at ``score``
        runner = Runner(ends)
        state = FieldState(3, 4, previous, 0, cands[0], None, None, candidates=cands, hinv="carried")
        checks = CoarseChecks(config, runner=runner)
        q, kept = checks.retry(state, None, np.array([7.0, 0.0]), score, cands[1], JointPass(1, 0.25, 8, 0), 0)
        return runner, state, q, kept

    runner, state, q, score = retry({0: 1.0, 1: 1.3, 2: 1.25}, 1.2)
    assert score == 1.2 and q[0] == 7.0 and not runner.starts  # 1.2 <= 1.12 * 1.1: in line, no retry
    runner, state, q, score = retry({0: 1.0, 1: 1.3, 2: 1.25}, 1.5)
    assert runner.starts == [2, 0]  # the last candidate first, the entry skipped, on until back in line
    assert runner.hinvs == [None, None]  # each try from scratch, as the pass itself
    assert score == 1.0 and q[0] == 100.0 and state.hinv == "from 0"  # the lowest end and its curvature
    history = state.history
    assert [h.get("kept") for h in history] == [None, True] and {h["stage"] for h in history} == {"retry"}
    assert [h["candidate"] for h in history] == [2, 0] and history[0]["reference"] == pytest.approx(1.1)
    runner, state, q, score = retry({0: 1.6, 1: 1.3, 2: 1.7}, 1.5)
    assert runner.starts == [2, 0] and score == 1.5 and q[0] == 7.0 and state.hinv == "carried"  # none beat it
    assert not any(h.get("kept") for h in state.history)


def test_stage_plan_naming_an_unknown_variable_exits_2(data, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[[stage]]\nname = "x"\nvariables = ["pelvis_height"]\n')
    rc = main(["track", str(data / "ds"), "--out", str(tmp_path / "r"), "--config", str(cfg), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "stage[0].variables: unknown pose variable 'pelvis_height'" in err


def test_unwritable_output_and_broken_dataset_exit_2(data, tmp_path, capsys):
    cheap = ["--config", str(data / "track.toml")]  # the tiny scene's scales
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        assert main(["track", str(data / "ds"), "--out", str(ro / "r"), *cheap, "--no-progress"]) == 2
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["track", str(data / "ds"), "--out", str(target / "r"), *cheap, "--no-progress"]) == 2
    assert "not writable" in capsys.readouterr().err
    import shutil

    broken = tmp_path / "ds"
    shutil.copytree(data / "ds", broken)
    next((broken / "camside").glob("*.png")).unlink()
    assert main(["track", str(broken), "--out", str(tmp_path / "r2"), *cheap, "--no-progress"]) == 2
    assert "camside" in capsys.readouterr().err


def test_stage_segments_follow_the_paper(data):
    from mitrack.data.stages import Stage

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction", "r_arm_abduction")),
                      Stage("legs", ("l_thigh_elevation", "r_thigh_elevation"))))  # fmt: skip
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None)
    names = [tr.body.segments[i].name for i in tr.hierarchy.stage_segments(0)]
    assert {"pelvis", "abdomen", "thorax", "head", "l_clavicle"} <= set(names)
    assert not any(n.endswith(("upper_arm", "forearm", "thigh", "calf")) for n in names)
    arms = [tr.body.segments[i].name for i in tr.hierarchy.stage_segments(1)]
    assert "l_forearm" in arms and "l_hand" in arms and "l_thigh" not in arms
    assert len(tr.hierarchy.stage_segments(2)) == len(tr.body.segments)


def test_a_later_trunk_stage_does_not_hide_the_torso(data):
    """The star jump tracks abdomen flexion after the pelvis: the pelvis stage must still
    draw the torso and head (at their current flexion), or the pelvis alone fits anywhere
    on the target's torso colour (it went 191 mm up onto the chest)."""
    from mitrack.data.stages import Stage

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("trunk", ("abdomen_flexion",)),
                      Stage("arms", ("l_arm_abduction", "r_arm_abduction"))))  # fmt: skip
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None)
    names = {tr.body.segments[i].name for i in tr.hierarchy.stage_segments(0)}
    assert {"pelvis", "abdomen", "thorax", "head", "l_clavicle", "l_thigh"} <= names
    assert not names & {"l_upper_arm", "r_upper_arm", "l_forearm", "l_hand"}


def test_stage_vetting_keeps_each_stage_from_its_best_candidate(data):
    """A wrong limb riding along with a better torso is swapped back, limb stage by limb
    stage, and only where the score improves (half-twist field 1, seed 2: arms 30 deg off)."""
    from mitrack.data.stages import Stage

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction", "r_arm_abduction"))))
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None)
    pel, arms = tr.V.indices(PELVIS), tr.V.indices(["l_arm_abduction", "r_arm_abduction"])
    truth = np.zeros(len(tr.V.variables))
    truth[arms] = 1.0

    class Quadratic:  # stands in for the colour score: squared distance from the truth
        def value(self, q, seed):
            return float(np.sum((q - truth) ** 2))

    start = truth.copy()
    start[pel] += 0.3  # torso off, arms right
    whole = truth.copy()
    whole[arms] = 1.5  # torso right, arms swung away
    worse = truth + 0.5
    q, _, swapped = tr.hierarchy.vet_stages(Quadratic(), whole, Quadratic().value(whole, 0), [start, worse, whole], 0)
    np.testing.assert_allclose(q, truth)
    assert swapped == ["arms<-start"]
    q, _, swapped = tr.hierarchy.vet_stages(Quadratic(), truth, 0.0, [start, worse, whole], 0)
    np.testing.assert_allclose(q, truth)  # nothing better: unchanged
    assert swapped == []
    # the torso stage is not vetted at the coarse scale (it once preferred a start 17 deg
    # off in twist there)...
    q, _, swapped = tr.hierarchy.vet_stages(Quadratic(), start, Quadratic().value(start, 0), [start, worse, truth], 0)
    np.testing.assert_allclose(q, start)
    assert swapped == []
    # ...but by the fine score's pick, orientation and position apart (field 9, seed 2:
    # one candidate's twist 13.5 deg off, the other's pelvis 16 mm to the side)
    (ip,), (it,) = tr.V.indices(["pelvis_lateral"]), tr.V.indices(["twist"])
    stages, whole = truth.copy(), truth.copy()
    stages[it] += 0.24
    whole[ip] += 0.016
    vet = tr.hierarchy.vet_stages
    q, _, swapped = vet(Quadratic(), stages, Quadratic().value(stages, 0), [start, stages, whole], 0, torso=True)
    np.testing.assert_allclose(q, truth)
    assert swapped == ["pelvis.orientation<-all"]
    # never from the start estimate, extrapolated rather than fitted (field 7, seed 2: its
    # twist, 20 deg off, scored better beside the whole body's position)
    start = truth.copy()
    start[arms] = 1.5
    vet = tr.hierarchy.vet_stages
    q, _, swapped = vet(Quadratic(), stages, Quadratic().value(stages, 0), [start, stages, stages], 0, torso=True)
    np.testing.assert_allclose(q[pel], stages[pel])
    assert swapped == []


def test_candidates_are_picked_at_the_fine_scale(data, monkeypatch):
    """With ``checks.pick_fine`` the fine score picks pass 0's candidate, not the coarse one
    that preferred a start estimate far off in twist."""
    from mitrack.data.stages import Stage
    from mitrack.track.config import CheckSettings

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)),))
    n_var = len(Dataset.load(data / "ds").load_body().variables.variables)
    start, stages, whole = np.zeros(n_var), np.ones(n_var), np.full(n_var, 2.0)

    class Prefers:  # stands in for the colour score at one scale: best at ``target``
        def __init__(self, target):
            self.target, self.evaluations = target, 0

        def value(self, q, seed):
            self.evaluations += 1
            return float(np.sum((q - self.target) ** 2))

    coarse, fine = Prefers(start), Prefers(stages)
    # fine: 3 candidates, then the torso's orientation and position from the whole body's
    for pick_fine, kept, n in ((True, "stages", 3 + 2), (False, "start", 0)):
        cfg = TrackConfig(checks=CheckSettings(pick_fine=pick_fine))
        tr = Tracker(Dataset.load(data / "ds"), cfg, plan=plan, log=lambda *a: None)
        asked = []

        def objective(frame, scale, segments, q0, asked=asked):
            asked.append(scale)
            return fine

        monkeypatch.setattr(tr, "objective", objective)
        fine.evaluations = 0
        q, name, swapped, evals = tr.hierarchy.pick(0, coarse, [start, stages, whole], start, 7)
        assert name == kept and swapped == [] and evals == n
        np.testing.assert_array_equal(q, stages if pick_fine else start)
        assert asked == ([0.5] if pick_fine else [])


def test_limb_scan_leaves_a_false_minimum_that_every_candidate_shares(data):
    """A limb angle held in a false minimum (half-twist field 2, seed 0: left thigh at 92
    deg, truth 32, a barrier between) moves to the best grid value around its start
    estimate; torso variables are not scanned, and a limb already right stays."""
    from mitrack.data.stages import Stage
    from mitrack.track.config import CheckSettings

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction", "r_arm_abduction"))))
    cfg = TrackConfig(checks=CheckSettings(limb_scan_deg=40.0, limb_scan_step_deg=10.0))
    tr = Tracker(Dataset.load(data / "ds"), cfg, plan=plan, log=lambda *a: None)
    il, ir = tr.V.indices(["l_arm_abduction", "r_arm_abduction"])
    pel = tr.V.indices(PELVIS)
    truth = np.zeros(len(tr.V.variables))
    truth[[il, ir]] = np.radians([32.0, 50.0])

    class TwoBasins:  # narrow true basin, wider false one at 92 deg (left arm), as measured
        calls = 0

        def value(self, q, seed):
            TwoBasins.calls += 1
            d = np.degrees(q[il] - truth[il])
            left = min(1.0 - np.exp(-((d / 12.0) ** 2)), 0.6 - 0.45 * np.exp(-(((d - 60.0) / 15.0) ** 2)))
            return float(left + np.sum((q[pel] - truth[pel]) ** 2) + np.degrees(q[ir] - truth[ir]) ** 2 * 1e-4)

    start = truth.copy()
    start[il] = np.radians(15.5)  # the extrapolated start, 16.5 deg short
    start[pel] += 0.01
    q = truth.copy()
    q[il] = np.radians(92.0)
    q[pel] += 0.02
    lo, hi = np.full(len(q), -10.0), np.full(len(q), 10.0)
    out, moved = tr.checks.scan_limbs(TwoBasins(), q, TwoBasins().value(q, 0), start, lo, hi, 0)
    assert abs(np.degrees(out[il]) - 35.5) < 1e-6  # the grid value nearest the truth (15.5 + 20)
    assert set(moved) == {"l_arm_abduction"} and moved["l_arm_abduction"] == pytest.approx(-56.5)
    np.testing.assert_array_equal(out[pel], q[pel])  # torso untouched
    # the grid, the limb's two neighbours, and the move confirmed at a second seed
    assert TwoBasins.calls <= 1 + 2 * 9 + 2 + 2
    right, moved = tr.checks.scan_limbs(TwoBasins(), out, TwoBasins().value(out, 0), start, lo, hi, 0)
    np.testing.assert_array_equal(right, out)  # nothing better on the grid: unchanged
    assert moved == {}


def test_limb_scan_does_not_move_a_limb_the_score_barely_sees(data):
    """A grid value that scores lower by less than ``limb_scan_margin``, or only at one
    render seed, is no move (half-twist field 5, seed 1: an arm moved 46 deg off on a
    0.07 % difference)."""
    from mitrack.data.stages import Stage

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction",))))
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None)
    (il,) = tr.V.indices(["l_arm_abduction"])
    q = np.zeros(len(tr.V.variables))
    q[il] = np.radians(40.0)
    lo, hi = np.full(len(q), -10.0), np.full(len(q), 10.0)

    class Barely:  # 0.07 % lower with the arm down, at every seed
        def value(self, q, seed):
            return 0.0153 * (1.0 - 0.0007 * (np.degrees(q[il]) < 0))

    class OneSeed:  # 5 % lower with the arm down, but only at the scan's seed
        def value(self, q, seed):
            return 0.0153 * (1.0 - (0.05 if seed == 0 else -0.01) * (np.degrees(q[il]) < 0))

    class Clearly:  # 5 % lower at every seed: moved
        def value(self, q, seed):
            return 0.0153 * (1.0 - 0.05 * (np.degrees(q[il]) < 0))

    start = q.copy()
    start[il] = np.radians(-6.0)
    for score in (Barely(), OneSeed()):
        out, moved = tr.checks.scan_limbs(score, q, score.value(q, 0), start, lo, hi, 0)
        assert moved == {} and np.array_equal(out, q)
    out, moved = tr.checks.scan_limbs(Clearly(), q, Clearly().value(q, 0), start, lo, hi, 0)
    assert np.degrees(out[il]) < 0 and set(moved) == {"l_arm_abduction"}


def test_limb_scan_keeps_a_limb_on_the_wall_of_a_narrow_well(data):
    """A limb on the wall of a well narrower than the grid (half-twist field 5, seed 1: the
    left arm 5.7 deg off in a well 10 deg wide, a flat basin 46 deg off scoring between
    the wall and the well) is not moved to the far basin: its neighbour half a grid step
    away, in the well, scores lower than the grid's best and is taken instead."""
    from mitrack.data.stages import Stage

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction",))))
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None)
    (il,) = tr.V.indices(["l_arm_abduction"])

    class Well:  # as measured at 8 spp: 0.01492 at the truth, 0.01534 at -5 deg, 0.01528 from -60 to -45
        def value(self, q, seed):
            d = np.degrees(q[il])
            well = 0.01492 + 0.0004 * min(1.0, (d / 5.0) ** 2)
            return float(min(well, 0.01528 + (0.0 if d < -44 else 0.0004)))

    q = np.zeros(len(tr.V.variables))
    q[il] = np.radians(5.7)
    start = np.zeros(len(q))
    start[il] = np.radians(-46.0)  # the extrapolated start in the far basin: the grid misses the well
    lo, hi = np.full(len(q), -10.0), np.full(len(q), 10.0)
    out, moved = tr.checks.scan_limbs(Well(), q, Well().value(q, 0), start, lo, hi, 0)
    assert moved == {}
    assert np.degrees(out[il]) == pytest.approx(0.7)  # the neighbour in the well, not -46
    assert Well().value(out, 0) < Well().value(q, 0)


def test_limb_scan_skips_the_grid_values_near_the_limb(data):
    """``limb_scan_skip`` steps around the current value are not scored (the coarse pass's
    own basin); the far grid values still are."""
    from mitrack.data.stages import Stage
    from mitrack.track.config import CheckSettings

    plan = StagePlan((Stage("pelvis", tuple(PELVIS)), Stage("arms", ("l_arm_abduction",))))
    (il,) = Tracker(Dataset.load(data / "ds"), TrackConfig(), plan=plan, log=lambda *a: None).V.indices(
        ["l_arm_abduction"])  # fmt: skip
    q = np.zeros(len(Dataset.load(data / "ds").load_body().variables.variables))
    q[il] = np.radians(40.0)
    lo, hi = np.full(len(q), -10.0), np.full(len(q), 10.0)
    for skip, nearest in ((0.5, 10.0), (1.5, 20.0)):
        tr = Tracker(Dataset.load(data / "ds"), TrackConfig(checks=CheckSettings(limb_scan_skip=skip)), plan=plan,
                     log=lambda *a: None)  # fmt: skip

        class Flat:
            seen = []

            def value(self, x, seed):
                self.seen.append(round(float(np.degrees(x[il])), 6))
                return 1.0

        flat = Flat()
        tr.checks.scan_limbs(flat, q, 1.0, q, lo, hi, 0)
        offsets = sorted({abs(a - 40.0) for a in flat.seen})
        assert offsets[0] == pytest.approx(nearest) and offsets[-1] == pytest.approx(40.0)


def test_a_limb_scan_move_must_beat_the_pass_repeated_without_it(data, monkeypatch):
    """The coarse pass is repeated from the unscanned pose too, and the fine score keeps
    the better of the two (with the torso wrong, a limb can compensate for it)."""
    from mitrack.track.config import JointPass
    from mitrack.track.phases import FieldState

    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), log=lambda *a: None)
    (il,) = tr.V.indices(["l_arm_abduction"])
    vetted = np.zeros(len(tr.V.variables))
    scanned = vetted.copy()
    scanned[il] = np.radians(-42.0)
    lo, hi = np.full(len(vetted), -10.0), np.full(len(vetted), 10.0)
    starts = []

    def repeated_pass(state, obj, q, plan, seed, stage="all", **extra):  # leaves its start where it is
        starts.append((q.copy(), stage))
        state.hinv = "repeated"
        return q.copy()

    monkeypatch.setattr(tr.passes, "run", repeated_pass)
    for prefer_scanned in (False, True):

        class Fine:
            def __init__(self, prefer_scanned):
                self.prefer_scanned, self.evaluations = prefer_scanned, 0

            def value(self, q, seed):
                self.evaluations += 1
                return 1.0 - 0.1 * ((q[il] < 0) == self.prefer_scanned)

        judge = Fine(prefer_scanned)
        monkeypatch.setattr(tr, "objective", lambda *a, judge=judge, **k: judge)
        state = FieldState(0, 0, [], 0, vetted, lo, hi, history=[{"stage": "unscanned"}], hinv="scanned")
        out, n = tr.checks.undo_scan(state, object(), scanned, vetted, JointPass(1, 0.25, 1, 0), 0)
        assert np.array_equal(starts[-1][0], vetted) and starts[-1][1] == "unscanned"  # repeated, unscanned
        assert np.array_equal(out, scanned if prefer_scanned else vetted)
        assert state.history[-1]["kept"] is (not prefer_scanned) and n == 2
        assert state.hinv == ("scanned" if prefer_scanned else "repeated")  # the kept pass's curvature


def test_valley_search_follows_the_softest_outline_direction(data):
    """A minimum displaced along the metric's softest direction (the pike valley, where
    coordinate-wise refinement crawls) is reached by the valley line search (``valley_search =
    "lines"``), monotonely."""
    from mitrack.optimise import OptimResult
    from mitrack.score.metric import motion_metric
    from mitrack.track.config import FineSettings

    ds = Dataset.load(data / "ds")
    tr = Tracker(ds, TrackConfig(fine=FineSettings(valley_directions=2, valley_search="lines")), log=lambda *a: None)
    idx = tr.V.indices(PELVIS)
    steps = tr.base_steps[idx]
    sc = tr.scene(1.0)
    q0 = ds.initial_q(tr.body)
    M = motion_metric(sc, q0, idx, steps) * np.outer(steps, steps)  # per squared increment
    w, U = np.linalg.eigh(M)
    soft = steps * U[:, 0]
    target = q0.copy()
    target[idx] += 5.0 * soft / np.abs(soft / steps).max()

    class Valley:  # the metric's own quadratic, centred off q0 along its softest direction
        scene = sc

        def value(self, q, seed):
            z = (q - target)[idx] / steps
            return float(z @ M @ z)

    f0 = Valley().value(q0, 0)
    res = tr.passes.valley(Valley(), OptimResult(q=q0, score=f0, evaluations=0), idx, steps,
                            tr.lower, tr.upper, 0)  # fmt: skip
    assert res.improved and res.score < 0.05 * f0
    assert np.abs((res.q - target)[idx] / steps).max() < 0.5  # within half an increment
    moves = [h for h in res.history if h["phase"] == "valley"]
    assert len(moves) == 2 and abs(abs(moves[0]["step"]) - 5.0) < 0.5 and moves[1]["step"] == 0.0
    same = tr.passes.valley(Valley(), OptimResult(q=target, score=0.0, evaluations=0), idx, steps,
                             tr.lower, tr.upper, 0)  # fmt: skip
    np.testing.assert_array_equal(same.q, target)  # nothing better: unchanged
    assert not same.improved


def test_newton_valley_step_reaches_a_minimum_off_the_metric_directions(data):
    """A minimum displaced along the metric's softest direction *and* along pelvis height
    (whose shadow signal the outline metric does not model: the half-twist's middle fields)
    is reached by the subspace-Newton valley step (soft directions plus the height axis),
    which line searches along the soft directions alone cannot do."""
    from mitrack.optimise import OptimResult
    from mitrack.score.metric import motion_metric
    from mitrack.track.config import FineSettings

    ds = Dataset.load(data / "ds")
    trackers = {m: Tracker(ds, TrackConfig(fine=FineSettings(valley_directions=2, valley_search=m)),
                           log=lambda *a: None) for m in ("newton", "lines")}  # fmt: skip
    tr = trackers["newton"]
    idx = tr.V.indices(PELVIS)
    steps = tr.base_steps[idx]
    sc = tr.scene(1.0)
    q0 = ds.initial_q(tr.body)
    M = motion_metric(sc, q0, idx, steps) * np.outer(steps, steps)
    _, U = np.linalg.eigh(M)
    move = 4.0 * U[:, 0] / np.abs(U[:, 0]).max() + 3.0 * np.eye(len(idx))[PELVIS.index("pelvis_vertical")]
    target = q0.copy()
    target[idx] += steps * move
    C = M + 0.05 * np.trace(M) / len(idx) * np.eye(len(idx))  # convex in every direction

    class Valley:
        scene = sc

        def value(self, q, seed):
            z = (q - target)[idx] / steps
            return float(z @ C @ z)

    f0 = Valley().value(q0, 0)
    start = OptimResult(q=q0, score=f0, evaluations=0)
    res = {m: t.passes.valley(Valley(), start, idx, steps, t.lower, t.upper, 0) for m, t in trackers.items()}
    assert res["newton"].score < 1e-3 * f0
    assert np.abs((res["newton"].q - target)[idx] / steps).max() < 0.05
    assert res["lines"].score > 100 * res["newton"].score
    sub = [h for h in res["newton"].history if h["phase"] == "subspace"]
    assert len(sub) == 1 and len(sub[0]["eigenvalues"]) == 3  # two soft directions and the height axis
    # 2r + r(r-1)/2 = 9 model evaluations, then the line search
    assert 9 < res["newton"].evaluations <= 9 + 6


def test_failure_flags_mark_score_jumps():
    s = np.array([0.02, 0.021, 0.019, 0.05, 0.02, 0.022])
    np.testing.assert_array_equal(failure_flags(s), [0, 0, 0, 1, 0, 0])


def test_airborne_fields_get_a_flight_fit(data, tmp_path, rng):
    import json
    import shutil
    from dataclasses import replace

    from mitrack.track.run import FLIGHT_CSV, write_flight_fit
    from mitrack.track.tracker import FieldResult

    root = tmp_path / "ds"
    shutil.copytree(data / "ds", root)
    text = (root / "dataset.toml").read_text().replace('truth = "truth.csv"', 'truth = "truth.csv"\nflight = [0, 2]')
    (root / "dataset.toml").write_text(text)
    ds = Dataset.load(root)
    lines = []
    tracker = Tracker(ds, _config(data), log=lines.append)
    assert tracker.kin is not None and any("airborne" in line for line in lines)
    assert Tracker(ds, replace(_config(data), ballistic=False), log=lines.append).kin is None
    truth = ds.truth(tracker.body)
    results = []
    for f, q in zip(ds.frames, truth.q):
        q = q.copy()
        q[:3] += rng.normal(0, 0.004, 3)  # m: tracked position errors
        results.append(FieldResult(int(f), [float(x) for x in q], 0.01, {}, 1.0, 10, 5))
    out = tmp_path / "run"
    out.mkdir()
    fit = write_flight_fit(tracker, results, out, lines.append)
    assert fit["file"] == FLIGHT_CSV and fit["frames"] == [0, 2] and len(fit["residual_rms_mm"]) == 3
    rows = list(csv.DictReader(open(out / FLIGHT_CSV)))
    assert [int(r["frame"]) for r in rows] == [0, 1, 2]
    # angles are kept, the translations moved so that the mass centres fall with g
    moved = []
    for r, res in zip(rows, results):
        assert float(r["twist_deg"]) == pytest.approx(np.degrees(res.q[tracker.V.index["twist"]]))
        q = np.array(res.q)
        q[:3] = [float(r[f"{n}_m"]) for n in ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")]
        moved.append(tracker.kin.mass_centre(q))
    dt = 1.0 / ds.fps
    second = (moved[2] - 2 * moved[1] + moved[0]) / dt**2  # m/s^2
    np.testing.assert_allclose(second, [0.0, 0.0, -9.81], atol=1e-3)  # (4 mm noise: tens of m/s^2)
    (out / "track.csv").write_text((out / FLIGHT_CSV).read_text())  # stand-in for the run's own
    (out / "run.json").write_text(json.dumps({"tracked": PELVIS, "flight_fit": fit}))
    res = evaluate(out, root / "truth.csv")
    assert set(res["flight_fit"]["variables"]) == {"pelvis_ap", "pelvis_lateral", "pelvis_vertical"}
    assert "flight fit" in table(res)
    # fewer than three airborne fields: no fit
    assert write_flight_fit(tracker, results[:2], tmp_path, lines.append) is None


def test_track_floor_starts_the_fine_pass_at_the_truth(data, tmp_path):
    """The tracker's floor (its last fine pass started at the truth) ends near the truth on a
    clean case and is scored beside the truth; a frame the truth lacks and a run with a bad
    ``track.csv`` are input errors."""
    from mitrack.track.floor import track_floor

    tr = Tracker(Dataset.load(data / "ds"), _config(data), log=lambda *a: None)
    lines = []
    r = track_floor(tr, [1], check_spp=4, seeds=1, log=lines.append)
    assert r["frames"] == [1] and set(r["variables"]) == set(PELVIS) and len(lines) == 1
    assert r["variables"]["pelvis_ap"]["unit"] == "mm" and r["variables"]["twist"]["unit"] == "deg"
    for name in PELVIS:  # a clean synthetic field: the floor lies within millimetres and a degree
        assert r["variables"][name]["max_error"] < (6.0 if name.startswith("pelvis_") else 1.5), name
    assert r["scores"]["floor"][0] <= 1.02 * r["scores"]["truth"][0] and r["scores"]["run"] == []
    with pytest.raises(InputError, match=r"frames \[7\] are not in .*truth.csv"):
        track_floor(tr, [7], check_spp=4, seeds=1, log=lines.append)
    bad = tmp_path / "run"
    bad.mkdir()
    (bad / "track.csv").write_text("frame,time_s,twist_deg\n1,0.02,abc\n")
    with pytest.raises(InputError, match=r"track.csv: row 2: column 'pelvis_.*': expected a number"):
        track_floor(tr, [1], bad, check_spp=4, seeds=1, log=lines.append)
    with pytest.raises(InputError, match="no track.csv there"):
        track_floor(tr, [1], tmp_path / "none", check_spp=4, seeds=1, log=lines.append)
    # a run 12 deg off in twist: the line from it to the truth descends to the truth's score
    rows = (data / "ds" / "truth.csv").read_text().splitlines()
    head = rows[0].split(",")
    k = head.index("twist_deg")
    off = [rows[0]] + [",".join(f"{float(c) + 12:.6f}" if j == k else c for j, c in enumerate(r.split(",")))
                       for r in rows[1:]]  # fmt: skip
    run = tmp_path / "off"
    run.mkdir()
    (run / "track.csv").write_text("\n".join(off) + "\n")
    r = track_floor(tr, [1], run, check_spp=4, seeds=1, log=lines.append, line=True)
    scores = r["line"]["scores"][0]
    assert r["line"]["t"][0] == 0.0 and r["line"]["t"][4] == 1.0 and len(scores) == len(r["line"]["t"])
    assert all(np.isfinite(scores)) and scores[0] > scores[4] and "line" in lines[-1]
    # scored in windows made at the run's pose (not the truth's, which the floor pass cached)
    from mitrack.track.floor import read_run_poses

    q_run = read_run_poses(run, tr.V)[1]
    fresh = Tracker(Dataset.load(data / "ds"), _config(data), log=lambda *a: None)
    fresh.bake(q_run)
    obj = fresh.objective(1, fresh.config.render.scale, None, q_run)
    assert scores[0] == pytest.approx(obj.value(q_run, 7000, 4), rel=1e-9)


def test_coarse_and_fine_passes_get_their_own_extra_steps(data, monkeypatch):
    """``coarse.extra_iterations`` bounds the coarse pass's steps past its count and
    ``fine.extra_iterations`` the fine passes' (the descent's stop on convergence)."""
    from mitrack import optimise
    from mitrack.track import passes

    seen, descent = [], optimise.gradient_descent

    def recording(*args, **kw):
        seen.append((kw["iterations"], kw["extra_iterations"]))
        return descent(*args, **kw)

    monkeypatch.setattr(passes.opt, "gradient_descent", recording)
    base = _config(data)
    cfg = replace(base, coarse=replace(base.coarse, iterations=2, extra_iterations=1),
                  fine=replace(base.fine, passes=1, iterations=1, extra_iterations=3))  # fmt: skip
    ds = Dataset.load(data / "ds")
    Tracker(ds, cfg, log=lambda *a: None).track_field(0, int(ds.frames[0]), [])
    assert (2, 1) in seen and (1, 3) in seen and set(seen) <= {(2, 1), (1, 3)}


def test_joint_passes_run_at_their_scales_with_their_steps(data):
    """The passes a field runs are the configured ones: the coarse pass at ``coarse.scale``
    with at most ``coarse.iterations`` line searches and no refinement, then ``fine.passes``
    at ``render.scale`` with ``fine.iterations`` and refinement; without fine passes every
    joint pass is gone and pass 0 works at ``render.scale``."""
    from dataclasses import replace

    from mitrack.track.config import CoarseSettings, FineSettings, RefineSettings

    ds = Dataset.load(data / "ds")
    base = _config(data)
    cfg = replace(
        base,
        coarse=replace(base.coarse, iterations=2, extra_iterations=0),
        fine=FineSettings(passes=2, iterations=1, extra_iterations=0, valley_directions=0),
        refine=RefineSettings(rounds=1),
    )
    res = Tracker(ds, cfg, log=lambda *a: None).track_field(0, int(ds.frames[0]), [])
    joint = [h for h in res.history if h["pass"] > 0 and h["stage"] == "all" and not h.get("recovery")]
    assert [(h["pass"], h["scale"]) for h in joint] == [(1, 0.5), (2, 1.0), (3, 1.0)]
    # a field the loss check finds lost runs them again, marked
    again = [h for h in res.history if h.get("recovery") and h["pass"] > 0 and h["stage"] == "all"]
    assert not again or [h["pass"] for h in again] == [1, 2, 3]
    assert 1 <= joint[0]["line_searches"] <= 2 and joint[0]["score"] == joint[0]["multi_score"]  # no refinement
    for h in joint[1:]:  # one step (a failed one may hand its step to the fallback), then refinement
        assert h.get("line_searches", 0) <= 1 and h["score"] <= h["multi_score"]
    assert res.history[0]["stage"] == "start" and {h["phase"] for h in res.history if h["pass"] == 0} - {
        "recover", "hypotheses"} == {"start", "parts"}  # fmt: skip
    none = replace(cfg, fine=FineSettings(passes=0), coarse=CoarseSettings(scale=0.5, iterations=2))
    assert none.joint_passes == [] and none.first_scale == 1.0
    res = Tracker(ds, none, log=lambda *a: None).track_field(0, int(ds.frames[0]), [])
    assert all(h["pass"] == 0 for h in res.history)


def test_final_passes_score_a_narrower_window_made_where_they_start(data, monkeypatch):
    """The passes at the final scale make their window at the pose they start from, dilated
    by ``final_window_margin``; with 0 they keep the field's window of the start estimate."""
    from dataclasses import replace

    from mitrack.track.config import FineSettings, RefineSettings

    ds = Dataset.load(data / "ds")
    made = []
    view = Tracker.view

    def recording(self, frame, scale, q_window, final=False):
        out = view(self, frame, scale, q_window, final)
        if scale == self.config.render.scale and not any(out is m[2] for m in made):  # a view made now
            made.append((final and self.config.render.final_window_margin > 0, np.array(q_window), out))
        return out

    monkeypatch.setattr(Tracker, "view", recording)
    pixels = {}
    for margin in (0.05, 0.0):
        base = _config(data)
        cfg = replace(base, render=replace(base.render, final_window_margin=margin),
                      coarse=replace(base.coarse, iterations=1), fine=FineSettings(iterations=1, valley_directions=0),
                      refine=RefineSettings(rounds=1))  # fmt: skip
        tr = Tracker(ds, cfg, log=lambda *a: None)
        made.clear()
        res = tr.track_field(0, int(ds.frames[0]), [])
        finals = [m for m in made if m[0]]
        coarse_end = next(h for h in res.history if h.get("pass") == 1 and h.get("stage") == "all")
        if margin:
            assert len(finals) == 1  # one window for the final passes and the field's final score
            _, q_window, final_view = finals[0]
            np.testing.assert_allclose(q_window[tr.tracked], coarse_end["q"])
            pixels[margin] = sum(int(w.sum()) for w in final_view.windows)
        else:
            assert finals == [] and len(made) == 1  # the start estimate's window only
            pixels[margin] = sum(int(w.sum()) for w in made[0][2].windows)
    assert pixels[0.05] < 0.9 * pixels[0.0]


def test_a_coarse_plate_is_the_block_mean_of_the_fine_one(data):
    """Where the coarse scale's pixels are 2x2 blocks of the fine scale's, the coarse plate
    is the fine plate's block mean: the same box-filtered empty studio as a coarse render
    (up to noise), and nothing rendered for it."""
    from mitrack.render.renderer import Renderer
    from mitrack.render.scene import Scene

    ds = Dataset.load(data / "ds")
    cfg = _config(data)
    assert (cfg.render.scale, cfg.coarse.scale) == (1.0, 0.5)  # the tiny studio's 120x90 images, 60x45
    tr = Tracker(ds, cfg, log=lambda *a: None)
    fine = tr.plate(1.0)
    renders = Renderer.total_renders
    coarse = tr.plate(0.5)
    assert Renderer.total_renders == renders
    rendered = Renderer(Scene(tr.spec, None, scale=0.5))
    for c, (f, p) in enumerate(zip(fine, coarse)):
        h, w = f.shape[0] // 2, f.shape[1] // 2
        assert p.shape == (h, w, 3)
        np.testing.assert_allclose(p, f.reshape(h, 2, w, 2, 3).mean((1, 3)), rtol=1e-6, atol=1e-7)
        ref, other = rendered.image(c, spp=256, seed=3), rendered.image(c, spp=256, seed=5)
        # as close to a 256-spp coarse render as another one is (the block mean has 4 x 64)
        assert np.abs(p - ref).mean() < 1.25 * np.abs(other - ref).mean()
        assert abs((p - ref).mean()) < 0.1 * np.abs(other - ref).mean()  # no bias


def test_passes_minimise_the_prior_with_the_score_and_record_the_image_score(data):
    """From the second field on a pass's objective holds the motion prior (``objective`` in
    its record); its ``score`` is the image score that the checks compare, the objective is
    left without the prior afterwards, and a zero weight gives no prior."""
    tr = Tracker(Dataset.load(data / "ds"), _config(data), log=lambda *a: None)
    first = tr.track_field(0, 0, [])
    assert all("objective" not in h or h["objective"] == h["score"] for h in first.history)
    seen = []
    run = tr.passes.run

    def spy(state, obj, q, plan, seed, stage="all", **extra):
        out = run(state, obj, q, plan, seed, stage, **extra)
        seen.append((state.prior, obj.prior, state.history[-1], obj.image_value(out, seed), out))
        return out

    tr.passes.run = spy
    tr.track_field(1, 1, [first])
    assert seen
    for prior, left, record, image, q in seen:
        assert prior is not None and prior.weight == pytest.approx(tr.config.start.prior_weight * first.score)
        assert prior.ref.tolist() == first.q  # the previous field's pose, in every pass
        assert left is None  # the checks after the pass see the image score only
        assert record["score"] == pytest.approx(image, rel=1e-12)  # the image score, not rendered again
        assert record["objective"] == pytest.approx(image + prior.value(q), rel=1e-12)
        assert record["objective"] > record["score"] or prior.value(q) == 0
    off = Tracker(Dataset.load(data / "ds"), replace(_config(data), start=StartSettings(prior_weight=0.0)),
                  log=lambda *a: None)  # fmt: skip
    assert off.motion_prior(1, [first]) is None


def test_a_render_scale_without_whole_pixels_is_an_input_error(data):
    """The tiny scene's 120x90 images at the default coarse scale 0.25 would be 30 x 22.5 px:
    the error names the setting and the camera, before anything renders."""
    tr = Tracker(Dataset.load(data / "ds"), TrackConfig(), log=lambda *a: None)
    with pytest.raises(InputError, match=r"dataset\.toml: track\.coarse\.scale = 0\.25 scales camera 'front'.s "
                                         r"120x90 images to 30 x 22\.5 px"):  # fmt: skip
        tr.scene(0.25)
    assert tr.scene(0.5).cameras[0].size == (60, 45)


def test_start_estimate_goes_where_the_silhouettes_put_a_body_that_jumped(data):
    """The second field has no velocity to extrapolate: a body 0.2 m above and 0.1 m ahead of
    the previous field's pose (beyond the start bound and pass 0's position scan) starts
    where the trunk colour's centroids put it, recorded as such; a body where the previous
    field left it keeps the previous pose."""
    from mitrack.track.phases import start_estimate
    from mitrack.track.tracker import FieldResult

    ds = Dataset.load(data / "ds")
    tr = Tracker(ds, _config(data), log=lambda *a: None)
    truth = ds.truth(tr.body)
    i_x, i_z = tr.V.indices(["pelvis_ap", "pelvis_vertical"])
    low = np.array(truth.q[1], float)
    low[i_z] -= 0.2
    low[i_x] -= 0.1
    state, q = start_estimate(tr, 1, 1, [FieldResult(0, list(low), 0.0, {}, 0.0, 0, 0)])
    assert state.history[0]["source"] == "silhouettes"
    moved = np.hypot(q[i_x] - truth.q[1][i_x], q[i_z] - truth.q[1][i_z])
    assert moved < 0.09 and np.array_equal(q, state.q_start)  # 224 mm off before; 1 px is 60 mm here
    state, q = start_estimate(tr, 1, 1, [FieldResult(0, list(truth.q[1]), 0.0, {}, 0.0, 0, 0)])
    assert "source" not in state.history[0] and np.array_equal(q, truth.q[1])


#: The tracking body's colour in the colour update's tests: unlike every part of the truth's.
WRONG = (0.9, 0.1, 0.6)


def _recoloured_dataset(data, tmp_path):
    """A copy of the tiny dataset whose tracking body is all :data:`WRONG` and whose colours' shading comes
    from the body's smooth twin (the truth's body); returns its folder and the true colours."""
    import shutil

    from mitrack.body.model import smooth_twin_path
    from mitrack.score.photometric import write_body_colours

    ds_dir = tmp_path / "ds"
    shutil.copytree(data / "ds", ds_dir)
    ds = Dataset.load(ds_dir)
    true = np.array([e.colour for e in ds.load_body().ellipsoids], float)
    write_body_colours(ds.body_path, np.tile(WRONG, (len(true), 1)), ds_dir / "recoloured.toml")
    text = (ds_dir / "dataset.toml").read_text()
    old = next(line for line in text.splitlines() if line.startswith("body = "))
    twin = smooth_twin_path(ds.body_path).as_posix()
    (ds_dir / "dataset.toml").write_text(text.replace(old, f'body = "recoloured.toml"\nshading_body = "{twin}"'))
    return ds_dir, true


def test_the_colour_update_samples_a_field_and_paints_the_next(data, tmp_path):
    from mitrack.score.photometric import delta_e_2000
    from mitrack.track.config import ColourSettings
    from mitrack.track.tracker import FieldResult

    ds_dir, true = _recoloured_dataset(data, tmp_path)
    cfg = _config(data)  # at twice the images' size: a few dozen pixels per part
    cfg = replace(cfg, colours=ColourSettings(update=True, fields=2), render=replace(cfg.render, scale=2.0))
    tr = Tracker(Dataset.load(ds_dir), cfg, log=lambda line: None)
    q0 = tr.dataset.truth(tr.body).q[0]
    history = []
    s = tr.colours.sample(0, q0, {}, 0, history)
    seen = [p for p, c in enumerate(s) if c is not None]
    assert len(s) == len(true) and len(seen) >= 5 and history[-1]["sampled"] == len(seen)
    got = np.array([s[p] for p in seen])
    de, de_wrong = delta_e_2000(got, true[seen]), delta_e_2000(np.tile(WRONG, (len(got), 1)), true[seen])
    assert np.median(de) < 3.0 and np.median(de) < 0.1 * np.median(de_wrong), (np.median(de), np.median(de_wrong))
    assert tr.colours.sample(0, q0, {"lost": True}, 0, history) is None
    assert history[-1]["sampled"] == 0 and "lost" in history[-1]["reason"]

    # the next field renders the samples' median: a part seen once takes that sample, one
    # seen in both the mean of the two (the median of two), one never seen keeps the file's
    other = [None if c is None else [0.2, 0.3, 0.4] for c in s]
    other[seen[0]] = None
    results = [FieldResult(f, list(q0), 0.0, {}, 0.0, 0, 0, colours=c) for f, c in ((0, s), (1, other))]
    tr.colours.apply(results)
    expect = np.tile(WRONG, (len(true), 1))
    expect[seen] = (np.array([s[p] for p in seen]) + 0.2 + np.arange(3) / 10) / 2
    expect[seen[0]] = s[seen[0]]
    for scale in (cfg.render.scale, 1.0):  # a scene made before the update and one made after it
        mesh = tr.scene(scale).mesh
        np.testing.assert_allclose(mesh.colours, np.clip(expect, 0, 1)[mesh.part], atol=1e-12)
    assert np.allclose(tr.scene(1.0).measured_mesh.colours, WRONG)  # the body file's colours are kept
    tr.colours.apply(results[:0] + [results[1]] * 3)  # only the last colours.fields samples count
    np.testing.assert_allclose(tr.colours.current[seen[1]], [0.2, 0.3, 0.4])


@pytest.mark.slow
def test_a_run_with_the_colour_update_writes_its_colours_and_resumes_alike(data, tmp_path):
    from mitrack.body.model import load_body
    from mitrack.track.colour_update import COLOURS_FILE
    from mitrack.track.config import ColourSettings

    ds_dir, true = _recoloured_dataset(data, tmp_path)
    cfg = _config(data)  # no loss check: the tiny case's untracked feet are off in every field
    cfg = replace(cfg, colours=ColourSettings(update=True, fields=5), render=replace(cfg.render, scale=2.0),
                  checks=replace(cfg.checks, lost_cm2=0.0))  # fmt: skip
    ds = Dataset.load(ds_dir)
    ref = track(ds, tmp_path / "ref", cfg, progress=False)
    assert all(r.colours is not None for r in ref)
    written = np.array([e.colour for e in load_body(tmp_path / "ref" / COLOURS_FILE).ellipsoids])
    seen = [p for p, c in enumerate(ref[0].colours) if c is not None]
    assert np.median(np.abs(written[seen] - true[seen])) < 0.2 * np.median(np.abs(np.subtract(WRONG, true[seen])))
    track(ds, tmp_path / "resumed", cfg, progress=False, stop_after=2)
    track(ds, tmp_path / "resumed", cfg, progress=False, resume=True)  # the third field from the checkpoint
    assert (tmp_path / "resumed" / "track.csv").read_text() == (tmp_path / "ref" / "track.csv").read_text()


def _displaced(tr, cfg, frame: int, reach_deg: float):
    """The truth of ``frame`` moved along the outline's softest direction by ``reach_deg`` on
    the variable moving most; returns it, the truth, the direction and the increments."""
    from mitrack.score.metric import motion_metric

    truth = tr.dataset.truth(tr.body).q[frame]
    idx = np.asarray(tr.tracked)
    last = cfg.joint_passes[-1]
    steps = tr.base_steps[idx] * last.shrink
    H = motion_metric(tr.scene(cfg.render.scale), truth, idx, steps)
    d = np.linalg.eigh(H * np.outer(steps, steps))[1][:, 0]
    lost = truth.copy()
    lost[idx] += reach_deg / (cfg.start.step_deg * last.shrink) * steps * d / np.abs(d).max()
    return lost, truth, d, steps


def test_soft_hypotheses_find_the_truth_along_a_soft_direction(data):
    """A pose displaced from the truth along the outline's softest direction by the starts'
    reach: one start of the opposite sense lands on the truth, and the end scoring lowest is
    there, below the displaced pose's score; the field's own records stay untouched."""
    from mitrack import optimise as opt
    from mitrack.track.hypotheses import soft_hypotheses
    from mitrack.track.phases import FieldState

    cfg = _config(data)
    cfg = replace(cfg, checks=replace(cfg.checks, recover_directions=2, recover_reach_deg=6.0))
    tr = Tracker(Dataset.load(data / "ds"), cfg, log=lambda line: None)
    lost, truth, d, steps = _displaced(tr, cfg, 1, 6.0)
    idx = np.asarray(tr.tracked)
    lo, hi = opt.bound_around(lost, tr.search, tr.lower, tr.upper)
    state = FieldState(1, 1, [], 1009, lost, lo, hi, history=[{"phase": "start"}], se={"twist": 1.0})
    q, se, record = soft_hypotheses(tr, state, lost)
    assert record["phase"] == "hypotheses" and len(record["starts"]) == 4
    assert q is not None and min(s["score"] for s in record["starts"]) < record["score"]
    along = lambda x: float(((x - truth)[idx] / steps) @ d / (d @ d))  # noqa: E731 (increments along d)
    assert abs(along(q)) < 0.2 * abs(along(lost)), (along(q), along(lost))
    ang = np.array([tr.V.variables[i].is_angle for i in idx])
    err = np.abs(q - truth)[idx]
    assert np.degrees(err[ang]).max() < 1.5 and err[~ang].max() < 0.010, err  # 1 px = 25 mm in these views
    assert se and state.history == [{"phase": "start"}] and state.se == {"twist": 1.0} and state.evaluations > 0


def test_a_field_still_lost_keeps_a_hypothesis_that_the_check_passes(data, monkeypatch):
    from mitrack import optimise as opt
    from mitrack.track.phases import FieldState, final_score

    cfg = _config(data)
    cfg = replace(cfg, checks=replace(cfg.checks, recover=False, recover_directions=1, recover_reach_deg=6.0))
    tr = Tracker(Dataset.load(data / "ds"), cfg, log=lambda line: None)
    lost, truth, _, _ = _displaced(tr, cfg, 1, 6.0)

    def check(frame, q, seed):  # the displaced pose is lost, any other not
        bad = np.allclose(q, lost)
        return {"lost": bad, "reason": "camera front: 90 cm2 (limit 70)" if bad else "", "excess": 1.3 * bad,
                "views": []}  # fmt: skip

    monkeypatch.setattr(tr.loss, "check", check)
    lo, hi = opt.bound_around(lost, tr.search, tr.lower, tr.upper)
    state = FieldState(1, 1, [], 1009, lost, lo, hi, q_final=lost.copy())
    score = final_score(tr, state, lost)
    q, score2, chk = tr.check_field(state, lost, score)
    record = state.history[-1]
    assert record["phase"] == "hypotheses" and record["kept"] and record["after"] == "not lost"
    assert not chk["lost"] and chk["recovered"] and not np.allclose(q, lost) and state.se
    assert score2 == record["final_score"] < score and np.allclose(state.q_final, q)

    # an end the check still calls lost is not kept: the lost pose, its score and its window stay
    monkeypatch.setattr(tr.loss, "check", lambda frame, q, seed: {"lost": True, "reason": "r", "excess": 1.3,
                                                                   "views": []})  # fmt: skip
    state = FieldState(1, 1, [], 1009, lost, lo, hi, q_final=lost.copy())
    q, score3, chk = tr.check_field(state, lost, score)
    assert np.array_equal(q, lost) and score3 == score and chk["lost"] and not chk["recovered"]
    assert not state.history[-1]["kept"] and state.history[-1]["after"] == "r" and "q" in state.history[-1]
    assert np.array_equal(state.q_final, lost)

    # without an end scoring lower the lost pose, its score and its fine window stay
    import mitrack.track.tracker as tracker_module

    monkeypatch.setattr(tracker_module, "soft_hypotheses", lambda tr, state, q: (None, {}, {"starts": []}))
    state = FieldState(1, 1, [], 1009, lost, lo, hi, q_final=lost.copy())
    q, score3, chk = tr.check_field(state, lost, score)
    assert np.array_equal(q, lost) and score3 == score and chk["lost"] and not chk["recovered"]
    assert not state.history[-1]["kept"] and np.array_equal(state.q_final, lost)
