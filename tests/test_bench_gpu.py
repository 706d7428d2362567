"""tools/bench_gpu.py: the agreement of two runs and the tool's errors (no GPU needed)."""

import pytest

HEADER = "frame,time_s,pelvis_ap_m,somersault_deg,score,flag,pelvis_ap_se_m,somersault_se_deg,flag_reason\n"


def _run(path, rows):
    path.mkdir(parents=True)
    (path / "track.csv").write_text(HEADER + "".join(",".join(str(x) for x in r) + "\n" for r in rows))
    return path


def test_agreement_in_mm_and_deg(tmp_path, load_tool):
    tool = load_tool("bench_gpu")
    a = _run(tmp_path / "a", [(0, 0.0, 0.100, 10.0, 0.01, 0, 0.001, 0.1, ""),
                              (1, 0.04, 0.200, 12.0, 0.01, 0, 0, 0, "")])  # fmt: skip
    b = _run(tmp_path / "b", [(0, 0.0, 0.103, 9.5, 0.01, 0, 0.009, 3.0, ""),
                              (1, 0.04, 0.199, 12.25, 0.01, 1, 0, 0, "x"),
                              (2, 0.08, 0.3, 14.0, 0.01, 0, 0, 0, "")])  # fmt: skip
    ag = tool.agreement(a, b)
    assert ag["frames"] == [0, 1]  # frame 2 is in one run only
    assert ag["variables"]["pelvis_ap_m"] == pytest.approx(3.0)  # mm
    assert ag["variables"]["somersault_deg"] == pytest.approx(0.5)  # deg
    assert "pelvis_ap_se_m" not in ag["variables"] and "time_s" not in ag["variables"]
    assert ag["worst"]["deg"] == {"variable": "somersault_deg", "difference": pytest.approx(0.5)}
    assert ag["worst"]["mm"]["variable"] == "pelvis_ap_m"
    assert ag["flags_differ"] == [1]
    c = _run(tmp_path / "c", [(5, 0.2, 0.1, 1.0, 0.01, 0, 0, 0, "")])
    with pytest.raises(ValueError, match="share no frame"):
        tool.agreement(a, c)
    from mitrack.io.errors import InputError

    bad = _run(tmp_path / "bad", [(0, 0.0, 0.1, "nan", 0.01, 0, 0, 0, "")])
    with pytest.raises(InputError, match=r"bad.track\.csv: line 2: somersault_deg"):
        tool.agreement(a, bad)


def test_compare_takes_the_runs_of_each_variant(tmp_path, load_tool):
    tool = load_tool("bench_gpu")
    works = {v: tmp_path / v for v in ("cpu", "gpu")}
    _run(works["cpu"] / "runs" / "case-a" / "seed0", [(0, 0.0, 0.1, 1.0, 0.01, 0, 0, 0, "")])
    _run(works["gpu"] / "runs" / "case-a" / "seed0", [(0, 0.0, 0.1, 1.2, 0.01, 0, 0, 0, "")])
    rec = {"seconds_per_field": 8.0, "renders_per_field": 700.0, "joint_centres": {"rms_mm": 3.0},
           "fields": {"lost": [], "flagged": []}}  # fmt: skip
    gpu = dict(rec, seconds_per_field=2.0)
    docs = {"cpu": {"cases": {"case-a-seed0": rec}}, "gpu": {"cases": {"case-a-seed0": gpu}}}
    out = tool.compare(docs, works, "cpu")["case-a-seed0"]
    assert "agreement" not in out["cpu"]
    assert out["gpu"]["speed_up"] == pytest.approx(4.0)
    assert out["gpu"]["agreement"]["variables"]["somersault_deg"] == pytest.approx(0.2)
    # a variant whose run folder is gone keeps its figures, with the reason beside them
    import shutil

    shutil.rmtree(works["gpu"] / "runs")
    out = tool.compare(docs, works, "cpu")["case-a-seed0"]
    assert out["gpu"]["seconds_per_field"] == 2.0 and "does not exist" in out["gpu"]["agreement_error"]


def test_bad_variants_exit_2(tmp_path, load_tool, capsys):
    tool = load_tool("bench_gpu")
    assert tool.main(["--variants", "llvm_ad_rgb", "--work", str(tmp_path), "--out", str(tmp_path / "g.json")]) == 2
    assert "two or more different variants" in capsys.readouterr().err


def test_a_variant_that_cannot_start_is_one_line_before_any_run(mi, tmp_path, load_tool, capsys):
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("this machine has a GPU: cuda_ad_rgb starts")
    tool = load_tool("bench_gpu")
    out = tmp_path / "g.json"
    assert tool.main(["--work", str(tmp_path / "w"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "variant cuda_ad_rgb does not start" in err[0] and "NVIDIA" in err[0]
    assert not (tmp_path / "w").exists() and not out.exists()  # nothing ran


def test_bench_suite_backend_error_exit_2(load_tool, monkeypatch, capsys):
    tool = load_tool("bench_suite")
    monkeypatch.setenv("MITRACK_VARIANT", "scalar_rgb")
    assert tool.main(["--quick", "--out", "unused.json"]) == 2
    assert "unknown variant 'scalar_rgb'" in capsys.readouterr().err
