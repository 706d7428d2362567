"""``report.html`` opened in a real browser (headless Chromium): tables and figures render.

The report of a tiny synthetic dataset (``mitrack synth``, three fields) and a hand-written
run of it, with image strips rendered at the run's scale, is loaded by Chromium from the
file system. A copy of the page with a probe script added (the report itself holds none)
records, after the load event, the page height and every image's decoded width as DOM
attributes; ``--dump-dom`` gives them back. A screenshot of the page is kept in
``test-artifacts/`` (git-ignored). Without Chromium (``tools/install.sh`` installs Debian's
``chromium``) the test is skipped, saying so, unless ``MITRACK_REQUIRE_BROWSER`` is set (CI
sets it after installing): then it fails.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from report_data import noisy_centres, write_track

from mitrack import cli
from mitrack.data.dataset import Dataset
from mitrack.io.files import read_image
from mitrack.io.landmarks import write_landmarks_csv

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
MOTION = """\
frame,time_s,pelvis_vertical_m,pelvis_ap_m,pelvis_lateral_m,twist_deg,somersault_deg,l_foot_elevation_deg,r_foot_elevation_deg
0,0.00,1.00,0.00,0.00,0,0,80,80
1,0.02,1.03,0.03,0.01,6,3,80,80
2,0.04,1.06,0.06,0.02,12,6,80,80
"""
TRACKED = ["pelvis_ap", "pelvis_vertical", "twist", "somersault"]
#: After the load event: the page height and each image's decoded size, as attributes.
PROBE = """<script>window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  imgs.forEach((im, i) => im.setAttribute("data-probe-width", String(im.complete ? im.naturalWidth : 0)));
  document.body.setAttribute("data-probe-height", String(document.documentElement.scrollHeight));
  document.body.setAttribute("data-probe-images", String(imgs.length));
  const tables = Array.from(document.querySelectorAll("table"));
  document.body.setAttribute("data-probe-tables", tables.map((t) => t.offsetHeight).join(" "));
});</script>"""


@pytest.fixture(scope="module")
def chromium():
    """The browser, checked before the report is made (a skip costs nothing)."""
    if CHROMIUM is None:
        if os.environ.get("MITRACK_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed but MITRACK_REQUIRE_BROWSER is set (tools/install.sh installs it)")
        pytest.skip("chromium is not installed (tools/install.sh installs Debian's chromium)")
    return CHROMIUM


@pytest.fixture(scope="module")
def report(tmp_path_factory, mi):
    root = tmp_path_factory.mktemp("report-browser")
    (root / "motion.csv").write_text(MOTION)
    synth = ["--motion", str(root / "motion.csv"), "--scene", "scenes/tiny-test.toml", "--out", str(root / "ds")]
    assert cli.main(["synth", *synth, "--spp", "1", "--no-progress"]) == 0
    ds = Dataset.load(root / "ds", check_images=False)
    body = ds.load_body()
    q = ds.truth(body).q.copy()
    q[:, body.variables.index["pelvis_ap"]] += 0.02  # the tracked poses 20 mm forward of the truth
    write_track(root / "run", ds, q, flagged=(1,), tracked=TRACKED)
    truth = ds.truth(body).q
    write_landmarks_csv(noisy_centres(body, truth, 0.01, seed=1), root / "lm.csv")
    write_landmarks_csv(noisy_centres(body, truth, 0.01, seed=2), root / "lm2.csv")
    out = root / "report"
    rc = cli.main(["report", str(root / "run"), "--digitised", str(root / "lm.csv"), "--repeat",
                   str(root / "lm2.csv"), "--out", str(out), "--strip-fields", "3"])  # fmt: skip
    assert rc == 0
    return out, ds


def _chromium(*args, timeout=120) -> str:
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True).stdout


def test_report_renders_in_headless_chromium(chromium, report, tmp_path):
    out, ds = report
    html = (out / "report.html").read_text()
    assert "<script" not in html and "http://" not in html and "https://" not in html  # self-contained
    n_images = html.count("<img ")
    assert n_images == 2 + len(ds.cameras)  # time histories, joint centres, a strip per camera
    probe = out / "probe.html"  # beside the report: the same file:// origin
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    profile = tmp_path / "profile"
    dom = _chromium(f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    body = re.search(r"<body([^>]*)>", dom).group(1)
    height = int(re.search(r'data-probe-height="(\d+)"', body).group(1))
    assert int(re.search(r'data-probe-images="(\d+)"', body).group(1)) == n_images
    tables = [int(h) for h in re.search(r'data-probe-tables="([\d ]*)"', body).group(1).split()]
    assert len(tables) == html.count("<table>") >= 3 and min(tables) > 40, tables  # laid out, with rows
    widths = [int(w) for w in re.findall(r'data-probe-width="(\d+)"', dom)]
    assert len(widths) == n_images and min(widths) > 100, widths  # every image decoded, none broken
    assert height > 2000  # tables, four figures, settings: a long page
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "report-browser.png"
    shot.unlink(missing_ok=True)
    _chromium(f"--user-data-dir={profile}", f"--screenshot={shot}", f"--window-size=1200,{min(height, 8000)}",
              (out / "report.html").as_uri())  # fmt: skip
    img = read_image(shot)
    assert img.shape[:2] == (min(height, 8000), 1200)
    assert np.asarray(img, float).std() > 10  # not a blank page
