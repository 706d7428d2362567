"""A regular (non-editable) install works outside the source tree.

Builds a wheel from a copy of the package, installs it into a fresh virtual environment
(``--system-site-packages`` for the dependencies, ``--no-deps`` for mitrack itself), and
from a folder outside the checkout checks that ``mitrack --help`` lists every command and
that every shipped data file (scenes, bodies, measurements, configs) is found through
:func:`mitrack.io.toml.scenes_dir` and ``importlib.resources``, then runs a tiny
``mitrack synth`` (the shipped ``scenes/tiny-test.toml``, two frames), ``mitrack track`` and
``mitrack evaluate`` there. Slow (a wheel build and a venv): run it with
``python -m pytest -m slow tests/test_install.py`` (``.ci/run`` does).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from mitrack.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
#: Package data that a wheel must carry, as globs relative to mitrack/.
DATA_GLOBS = ("scenes/*.toml", "scenes/bodies/*.toml", "scenes/bodies/measurements/*.toml", "configs/*.toml",
              "configs/motions/*.csv", "configs/motions/*.md")  # fmt: skip

pytestmark = pytest.mark.slow


def _run(cmd, cwd, env, timeout=600):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} failed ({res.returncode}):\n{res.stdout}\n{res.stderr}"
    return res.stdout


def _setuptools_is_recent() -> bool:
    """Whether the installed setuptools builds this pyproject.toml (>= 77: SPDX license)."""
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 77


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(python, mitrack, cwd, env)`` of a fresh venv holding mitrack's wheel, outside the checkout."""
    tmp = tmp_path_factory.mktemp("install")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MITRACK_SCENES", "PYTHONHOME")}
    # build from a copy, so that the checkout gets no build/ or egg-info folder
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "mitrack", src / "mitrack", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    dist = tmp / "dist"
    isolation = ["--no-build-isolation"] if _setuptools_is_recent() else []
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-w", dist, src], tmp, env)
    (wheel,) = dist.glob("mitrack-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    _run([python, "-m", "pip", "install", "--no-deps", "--no-index", wheel], tmp, env)
    # An editable install of mitrack among the system site-packages adds an import hook that
    # would fill in any subpackage the wheel lacks; the venv drops that hook at start-up.
    site = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env).strip()
    (Path(site) / "sitecustomize.py").write_text(
        "import sys\n"
        "sys.meta_path[:] = [f for f in sys.meta_path\n"
        "                    if not ('editable' in getattr(f, '__module__', '') and 'mitrack' in f.__module__)]\n"
    )
    cwd = tmp / "elsewhere"
    cwd.mkdir()
    return python, env_dir / "bin" / "mitrack", cwd, env


def test_the_installed_package_is_the_wheel(installed):
    python, _, cwd, env = installed
    script = "import mitrack, mitrack.commands.demo as d; print(mitrack.__file__); print(d.__file__)"
    for where in _run([python, "-c", script], cwd, env).split():
        assert Path(where).is_relative_to(python.parent.parent), f"{where} is not the venv's"


def test_help_lists_every_command(installed):
    _, mitrack, cwd, env = installed
    out = _run([mitrack, "--help"], cwd, env)
    missing = [name for name in COMMANDS if name not in out]
    assert not missing, f"mitrack --help from a wheel lacks {missing}:\n{out}"


def test_shipped_data_is_found(installed):
    python, _, cwd, env = installed
    shipped = sorted(p.relative_to(ROOT / "mitrack").as_posix() for g in DATA_GLOBS for p in (ROOT / "mitrack").glob(g))
    assert any(s.startswith("scenes/bodies/") for s in shipped)
    script = (
        "import sys\n"
        "from importlib.resources import files\n"
        "from mitrack.io.toml import scenes_dir\n"
        "from mitrack.body.model import default_body_path, load_body\n"
        "root = files('mitrack')\n"
        "missing = [n for n in sys.argv[1:] if not (root / n).is_file()]\n"
        "assert not missing, f'not in the installed package: {missing}'\n"
        "assert (scenes_dir() / 'synthetic-3view.toml').is_file(), scenes_dir()\n"
        "body = load_body(default_body_path())\n"
        "print(scenes_dir(), len(body.segments))\n"
    )
    out = _run([python, "-c", script, *shipped], cwd, env)
    assert str(ROOT) not in out, f"the shipped data was found in the checkout, not the venv: {out}"


#: Two frames of a slow rise with a twist, inside the tiny-test cameras (a subset of the
#: motion of tests/test_track.py).
TINY_MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
"""
#: The cheap tracking config of tests/test_track.py.
TINY_CONFIG = (Path(__file__).parent / "data" / "tiny-track.toml").read_text()


@pytest.fixture(scope="module")
def synthesised(installed):
    """A two-frame dataset written by the installed ``mitrack synth`` from the shipped tiny scene."""
    _, mitrack, cwd, env = installed
    (cwd / "motion.csv").write_text(TINY_MOTION)
    _run([mitrack, "synth", "--motion", "motion.csv", "--scene", "scenes/tiny-test.toml", "--out", "ds",
          "--spp", "4", "--no-progress"], cwd, env)  # fmt: skip
    return cwd / "ds"


def test_installed_wheel_synthesises_from_the_shipped_scene(installed, synthesised):
    python, _, cwd, env = installed
    text = (synthesised / "dataset.toml").read_text()
    assert 'scene = "scenes/tiny-test.toml"' in text and 'body = "scenes/bodies/reference-male.toml"' in text
    assert sorted(p.name for p in (synthesised / "camfront").glob("*.png")) == ["0000.png", "0001.png"]
    # the dataset loads (every image decoded and checked) in the installed package
    script = "from mitrack.data.dataset import Dataset; ds = Dataset.load('ds'); print(ds.scene_path)"
    assert str(python.parent.parent) in _run([python, "-c", script], cwd, env)


def test_installed_wheel_tracks_and_evaluates(installed, synthesised):
    _, mitrack, cwd, env = installed
    (cwd / "track.toml").write_text(TINY_CONFIG)
    _run([mitrack, "track", "ds", "--out", "run", "--config", "track.toml", "--no-progress"], cwd, env)
    rows = (cwd / "run" / "track.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("frame,time_s,")
    out = _run([mitrack, "evaluate", "run", "--truth", "ds/truth.csv", "--json", "eval.json"], cwd, env)
    assert "pelvis_vertical" in out and (cwd / "eval.json").is_file()
