"""The profile of a field: Dr.Jit's kernel times, cumulative times by function, one tiny field."""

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


def test_a_tiny_field_is_profiled(tmp_path, mi):
    from mitrack.data.dataset import Dataset
    from mitrack.report.profile import profile_fields
    from mitrack.track.config import TrackConfig

    motion = (
        "frame,time_s,pelvis_vertical_m,pelvis_ap_m,l_foot_elevation_deg,r_foot_elevation_deg\n"
        "0,0.00,1.00,0.00,80,80\n1,0.02,1.03,0.03,80,80\n"
    )  # inside the tiny views
    (tmp_path / "m.csv").write_text(motion)
    assert main(["synth", "--motion", str(tmp_path / "m.csv"), "--scene", "scenes/tiny-test.toml",
                 "--out", str(tmp_path / "ds"), "--spp", "8", "--no-progress"]) == 0  # fmt: skip
    cfg = TrackConfig.from_file(Path(__file__).parent / "data" / "tiny-track.toml")
    out = profile_fields(Dataset.load(tmp_path / "ds"), cfg, fields=2)
    assert [f["frame"] for f in out["fields"]] == [0, 1]
    for f in out["fields"]:
        assert f["renders"] > 0 and f["wall_s"] > 0
        assert set(f["phases_s"]) == set(PHASES) and set(f["operations_s"]) == set(OPERATIONS)
        assert 0 < sum(f["phases_s"].values()) <= 1.05 * f["wall_s"]
        assert f["operations_s"]["forward scores"] > 0 and f["drjit_s"]["kernels"] > 0
        busy = f["drjit_s"]["execution"] + f["drjit_s"]["codegen"] + f["drjit_s"]["backend"]
        assert f["python_s"] == pytest.approx(max(f["wall_s"] - busy, 0.0))
    assert out["mean"]["wall_s"] == pytest.approx(out["fields"][1]["wall_s"])
