"""mitrack.optimise as a layer: pure numpy/scipy, one public API, shared helpers that behave."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mitrack
from mitrack import optimise as opt

ROOT = Path(mitrack.__file__).resolve().parents[1]

_IMPORT_ALL = """
import importlib, json, pkgutil, sys
import mitrack.optimise as pkg
names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__, "mitrack.optimise."))
for name in names:
    importlib.import_module(name)
print(json.dumps({"modules": names, "loaded": sorted(sys.modules)}))
"""


def test_every_optimise_module_imports_neither_mitsuba_nor_drjit_nor_another_layer():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=True, timeout=120)  # fmt: skip
    got = json.loads(out.stdout.strip().splitlines()[-1])
    expected = {"common", "descent", "finite_differences", "linesearch", "refine", "search", "start", "subspace"}
    assert {name.rsplit(".", 1)[1] for name in got["modules"]} >= expected
    loaded = got["loaded"]
    assert not [m for m in loaded if m.split(".")[0] in ("mitsuba", "drjit")]
    mitrack_modules = [m for m in loaded if m.split(".")[0] == "mitrack"]
    assert all(m == "mitrack" or m.startswith("mitrack.optimise") for m in mitrack_modules), mitrack_modules


def test_the_package_exports_its_public_api():
    for name in opt.__all__:
        assert not name.startswith("_") and getattr(opt, name) is not None
    assert opt.gradient_descent is opt.descent.gradient_descent
    assert opt.line_search is opt.linesearch.line_search
    assert issubclass(opt.RefineResult, opt.OptimResult)
    for name in ("MAX_ANGLE_CHANGE", "MAX_POSITION_CHANGE"):  # the tracker's settings hold the defaults
        assert not hasattr(opt, name) and not hasattr(opt.descent, name)


def test_counted_score_counts_holds_the_seed_and_never_lets_a_failed_render_win():
    seen = []

    def f(q, seed):
        seen.append(seed)
        return np.nan if q[0] > 1 else float(q[0] ** 2)

    fc = opt.CountedScore(f, 17)
    assert fc(np.array([0.5])) == 0.25 and fc(np.array([2.0])) == np.inf
    assert fc.n == 2 and seen == [17, 17]


def test_with_values_copies_and_start_point_rescores_only_a_moved_start():
    q = np.array([1.0, 2.0, 3.0])
    out = opt.with_values(q, [0, 2], [9.0, 8.0])
    assert out.tolist() == [9.0, 2.0, 8.0] and q.tolist() == [1.0, 2.0, 3.0]
    fc = opt.CountedScore(lambda x, s: float(x.sum()), 0)
    qs, f0 = opt.start_point(fc, q, np.array([1]), np.array([0.0]), np.array([5.0]), 99.0)
    assert f0 == 99.0 and fc.n == 0 and qs.tolist() == q.tolist()  # inside: the caller's score
    qs, f0 = opt.start_point(fc, q, np.array([1]), np.array([0.0]), np.array([1.5]), 99.0)
    assert qs.tolist() == [1.0, 1.5, 3.0] and f0 == 5.5 and fc.n == 1  # projected: scored again


def test_check_arguments_names_the_caller_and_the_bad_value():
    q, idx, lo, hi, steps = opt.check_arguments("f", [0.0, 1.0], np.array([1]), [-1, -1], [2, 2], steps=[0.1])
    assert lo.tolist() == [-1.0] and hi.tolist() == [2.0] and steps.tolist() == [0.1]
    with pytest.raises(ValueError, match=r"caller\(\): q must be finite, got \[nan"):
        opt.check_arguments("caller", [np.nan], np.array([0]), [0.0], [1.0])
    with pytest.raises(ValueError, match=r"caller\(\): idx must be a 1-D integer array"):
        opt.check_arguments("caller", [0.0], np.array([0.5]), [0.0], [1.0])
    with pytest.raises(ValueError, match=r"caller\(\): spacing has length 1, expected 2"):
        opt.as_vector("caller", "spacing", [1.0], 2)


def test_parabola_vertex():
    assert opt.parabola_vertex([0.0, 1.0, 3.0], [4.0, 1.0, 1.0]) == pytest.approx(2.0)  # (t - 2)^2
    assert opt.parabola_vertex([0.0, 1.0, 2.0], [1.0, 1.0, 1.0]) == 1.0  # flat: the middle sample
