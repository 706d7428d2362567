"""The profile of a field: Dr.Jit's kernel times, cumulative times by function, one tiny field;
the split of one forward score (``tools/profile_forward.py``)."""

import cProfile
import pstats
import time
from pathlib import Path

import pytest

from mitrack.cli import main
from mitrack.report.profile import OPERATIONS, PHASES, cumulative_seconds, kernel_times


def test_kernel_times_split_execution_codegen_and_compilation(mi):
    import drjit as dr

    history = [
        {"type": dr.KernelType.JIT, "execution_time": 5.0, "codegen_time": 1.0, "backend_time": 30.0,
         "cache_hit": False, "cache_disk": False},  # compiled: counts its backend time
        {"type": dr.KernelType.JIT, "execution_time": 7.0, "codegen_time": 2.0, "backend_time": 0.0,
         "cache_hit": False, "cache_disk": True},  # from the disk cache
        {"type": dr.KernelType.Memcpy, "execution_time": 3.0},
    ]  # fmt: skip
    t = kernel_times(history)
    assert t["execution"] == pytest.approx(0.015) and t["codegen"] == pytest.approx(0.003)
    assert t["backend"] == pytest.approx(0.030) and (t["kernels"], t["compiled"]) == (2, 1)


def _sleep_in_value():
    time.sleep(0.05)


def test_cumulative_seconds_match_by_file_and_name():
    prof = cProfile.Profile()
    prof.enable()
    _sleep_in_value()
    prof.disable()
    stats = pstats.Stats(prof)
    got = cumulative_seconds(stats, {"mine": ("tests/test_profile.py", "_sleep_in_value"),
                                     "other file": ("score/objective.py", "_sleep_in_value")})  # fmt: skip
    assert 0.05 <= got["mine"] < 0.5 and got["other file"] == 0.0


TINY_CONFIG = Path(__file__).parent / "data" / "tiny-track.toml"


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory, mi):
    """Two fields of the tiny scene, truth included."""
    root = tmp_path_factory.mktemp("profile")
    motion = (
        "frame,time_s,pelvis_vertical_m,pelvis_ap_m,l_foot_elevation_deg,r_foot_elevation_deg\n"
        "0,0.00,1.00,0.00,80,80\n1,0.02,1.03,0.03,80,80\n"
    )  # inside the tiny views
    (root / "m.csv").write_text(motion)
    assert main(["synth", "--motion", str(root / "m.csv"), "--scene", "scenes/tiny-test.toml",
                 "--out", str(root / "ds"), "--spp", "8", "--no-progress"]) == 0  # fmt: skip
    return root / "ds"


def test_a_tiny_field_is_profiled(tiny_dataset):
    from mitrack.data.dataset import Dataset
    from mitrack.report.profile import profile_fields
    from mitrack.track.config import TrackConfig

    cfg = TrackConfig.from_file(TINY_CONFIG)
    out = profile_fields(Dataset.load(tiny_dataset), cfg, fields=2)
    assert [f["frame"] for f in out["fields"]] == [0, 1]
    for f in out["fields"]:
        assert f["renders"] > 0 and f["wall_s"] > 0
        assert set(f["phases_s"]) == set(PHASES) and set(f["operations_s"]) == set(OPERATIONS)
        assert 0 < sum(f["phases_s"].values()) <= 1.05 * f["wall_s"]
        assert f["operations_s"]["forward scores"] > 0 and f["drjit_s"]["kernels"] > 0
        busy = f["drjit_s"]["execution"] + f["drjit_s"]["codegen"] + f["drjit_s"]["backend"]
        assert f["python_s"] == pytest.approx(max(f["wall_s"] - busy, 0.0))
    assert out["mean"]["wall_s"] == pytest.approx(out["fields"][1]["wall_s"])


def test_forward_profile_splits_the_score_the_tracker_uses(tiny_dataset, load_tool, tmp_path):
    """The tool's window score is the objective's (per camera, same seed), and its split of an
    evaluation adds up to the evaluation's time."""
    import json

    import numpy as np

    from mitrack.data.dataset import Dataset
    from mitrack.track.config import TrackConfig
    from mitrack.track.tracker import Tracker

    tool = load_tool("profile_forward")
    ds = Dataset.load(tiny_dataset)
    tracker = Tracker(ds, TrackConfig.from_file(TINY_CONFIG), log=lambda line: None)
    q = ds.truth(tracker.body).q[1]
    obj = tracker.objective(int(ds.frames[1]), 1.0, None, q)
    obj.scene.set_pose(q)
    diff = np.array(tool.window_scores(tool.window_inputs(obj), 5), np.float64)
    per_camera = [diff[s].mean() for s in obj._window_list()[0].slices()]
    assert obj.value(q, seed=5) == pytest.approx(np.mean(per_camera), rel=1e-6)

    out = tmp_path / "forward.json"
    assert tool.main(["--dataset", str(tiny_dataset), "--out", str(out), "--field", "1", "--poses", "4",
                      "--config", str(TINY_CONFIG)]) == 0  # fmt: skip
    got = json.loads(out.read_text())
    assert set(got["scales"]) == {"0.5", "1.0"} and got["triangles"] > 0
    for split in got["scales"].values():
        assert split["evaluations"] == 3 and split["pixels"] > 0
        parts = ("pose_and_scene_update_ms", "kernels_ms", "ir_generation_ms", "compilation_ms", "rest_ms")
        assert sum(split[k] for k in parts) == pytest.approx(split["ms_per_evaluation"], rel=1e-6)
        assert split["kernels_ms"] > 0 and split["pose_and_scene_update_ms"] > 0
    frozen = got["frozen"]
    assert frozen["poses"] == 4 and len(frozen["traced"]) == 4 and frozen["recordings"] >= 1
    assert np.all(np.isfinite(frozen["traced"]))
