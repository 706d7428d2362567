"""The README's headline claim: the synthetic half-twist is tracked within the paper's Table 1.

The whole 11-field flight is synthesised (smooth truth body, ``synthetic-3view``, 32 spp at
half resolution, as ``tools/bench_track.py`` does), tracked with the default settings and
the ellipsoid body, and every variable's RMS error is compared with Yeadon, Trewartha &
Knight (2004), Table 1 (the claim the README makes; maximum errors are reported in
docs/results.md). Takes several minutes on 2 cores: run it on purpose with
``python3 -m pytest -q -m slow``.
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    from mitrack.body.model import default_body_path
    from mitrack.data.dataset import Dataset
    from mitrack.data.synth import SynthSettings, synthesise
    from mitrack.io.toml import scenes_dir
    from mitrack.report.evaluate import evaluate
    from mitrack.track.run import TrackConfig, track

    root = tmp_path_factory.mktemp("halftwist")
    data, run = root / "dataset", root / "run"
    synthesise("half-twist", scenes_dir() / "synthetic-3view.toml", data, body_track=default_body_path(),
               settings=SynthSettings(spp=32, scale=0.5), frames=(0, 11), progress=False)  # fmt: skip
    results = track(Dataset.load(data), run, TrackConfig(save_images=False), progress=False)
    assert len(results) == 11
    return evaluate(run, data / "truth.csv")


def test_every_rms_error_is_within_the_papers_table_1(evaluation):
    from mitrack.report.evaluate import PAPER_TABLE1

    over = []
    for name, (_, _, paper_rms) in PAPER_TABLE1.items():
        got = evaluation["variables"][name]
        assert got["max_error"] >= got["rms_error"] >= 0.0
        if got["rms_error"] > paper_rms:
            over.append(f"{name} {got['rms_error']:.3f} {got['unit']} against {paper_rms}")
    assert not over, "over the paper's Table 1: " + "; ".join(over)
