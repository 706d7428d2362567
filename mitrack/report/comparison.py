"""``mitrack report``: a tracked run against digitised data, as files a supervisor opens.

:func:`write_report` reads the run (:func:`mitrack.report.compare.load_run`), the digitised
data and its optional repeat (:func:`mitrack.report.digitised.read_digitised`), computes every
number (:func:`mitrack.report.compare.compare`) and writes into the report folder:

- ``report.html``: one self-contained page (:mod:`mitrack.report.html`);
- ``report.json``: every number, the sources, the run's settings and the software versions;
- ``variables.csv``, ``joints.csv``, ``left_right.csv``, ``fields.csv``, ``time_histories.csv``;
- ``figures/``: ``time_histories.png``/``.svg``, ``joints.png``/``.svg``, ``strip_<camera>.png``
  (and ``images/`` when the strips' model images had to be rendered).

Everything is read and checked before the first file is written. Against a synthetic
dataset's own ``truth.csv`` the variables take the paper's Table 1 layout (range, max and RMS
error beside the paper's); otherwise Table 2's (RMS and max difference, precision beside).
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path

import numpy as np

__all__ = ["write_report", "software_versions", "DEFAULT_STRIP_FIELDS"]

#: Fields shown in the image strips unless told otherwise (evenly spaced over the run).
DEFAULT_STRIP_FIELDS = 5


def software_versions() -> dict:
    """Versions of mitrack, Python and the libraries the numbers depend on."""
    from importlib import metadata

    from .. import __version__

    out = {"mitrack": __version__, "python": platform.python_version()}
    for pkg in ("mitsuba", "drjit", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _finite(x):
    """A JSON-safe copy: NaN and infinities become None, numpy scalars plain numbers."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _is_truth(digitised, ds) -> bool:
    """Whether the digitised file is the dataset's own ``truth.csv`` (the Table 1 layout)."""
    if not isinstance(digitised, (str, Path)) or ds.truth_file is None:
        return False
    try:
        return Path(digitised).resolve() == (ds.root / ds.truth_file).resolve()
    except OSError:
        return False


def _settings(run) -> dict:
    info = run.info
    keep = ("seed", "seconds_per_field", "renders_per_field", "tracked")
    out = {k: info[k] for k in keep if k in info}
    out["config"] = info.get("config", "not recorded (no run.json)")
    if "flight_fit" in info:
        out["flight_fit"] = info["flight_fit"]
    out["backend (tracking)"] = info.get("backend", "not recorded")
    return out


def _csv_tables(result: dict) -> dict:
    """File name -> (header, rows) of the report's CSV files (mm, deg; empty cells where absent)."""
    v, j = result["variables"], result["joints"]
    tables = {
        "variables.csv": (["variable", "unit", "frames", "range", "rms", "max", "mean", "rms_unflagged",
                           "precision_rms", "precision_max"],
                          [[n, r["unit"], r["frames"], r["range"], r["rms"], r["max"], r["mean"], r["rms_unflagged"],
                            r.get("precision_rms"), r.get("precision_max")] for n, r in v.items()]),
        "joints.csv": (["joint_centre", "frames", "rms_mm", "max_mm", "precision_rms_mm", "precision_max_mm"],
                       [[n, r["frames"], r["rms_mm"], r["max_mm"], r.get("precision_rms_mm"),
                         r.get("precision_max_mm")] for n, r in j.items()]),
        "fields.csv": (["frame", "time_s", "flag", "score", "joint_rms_mm", "reason"],
                       [[f["frame"], f["time_s"], int(f["flag"]), f["score"], f["joint_rms_mm"], f.get("reason", "")]
                        for f in result["fields"]]),
    }  # fmt: skip
    lr = [[k, p["name"], p["left"], p["right"], p.get("left_precision"), p.get("right_precision")]
          for k, pairs in result["left_right"].items() for p in pairs]  # fmt: skip
    tables["left_right.csv"] = (["table", "name", "left_rms", "right_rms", "left_precision", "right_precision"], lr)
    th = []
    for name, s in result["series"].items():
        for k, f in enumerate(s["frames"]):
            th.append([f, name, s["unit"], s["tracked"][k], s.get("digitised", [None] * (k + 1))[k],
                       s.get("repeat", [None] * (k + 1))[k]])  # fmt: skip
    tables["time_histories.csv"] = (["frame", "variable", "unit", "tracked", "digitised", "repeat"], th)
    return tables


def _write_csvs(out: Path, result: dict) -> None:
    from ..io.files import write_table_csv

    for name, (header, rows) in _csv_tables(result).items():
        clean = [["" if c is None or (isinstance(c, float) and not math.isfinite(c)) else c for c in r] for r in rows]
        write_table_csv(out / name, header, clean)


def _figures(out: Path, result: dict, strips: dict) -> dict:
    from .figures import image_strip, joint_bars, time_histories

    fig = out / "figures"
    figures = {}
    if result["series"]:
        figures["histories"] = time_histories(result["series"], result["flagged"], fig / "time_histories")[0]
    if result["joints"]:
        figures["joints"] = joint_bars(result["joints"], fig / "joints")[0]
    figures["strips"] = {cam: image_strip(cam, fields, fig / f"strip_{cam}")[0] for cam, fields in strips.items()}
    return figures


def write_report(run, digitised, out, repeat=None, dataset=None, map_spec: str | None = None, up: str | None = None,
                 strip_fields: int = DEFAULT_STRIP_FIELDS, render: bool = True) -> dict:  # fmt: skip
    """Compare a run with digitised data and write the report folder.

    Parameters
    ----------
    run : str or Path
        The run folder (``track.csv``, ``run.json``).
    digitised : str, Path or Landmarks
        A motion CSV of pose variables, a landmark file (TRC, C3D, CSV), or landmarks
        triangulated from 2D points (:mod:`mitrack.report.digitised`).
    out : str or Path
        The report folder (made; files in it are replaced).
    repeat : str, Path or Landmarks, optional
        A second digitisation of the same footage: its difference from ``digitised`` is the
        digitising precision.
    dataset : str or Path, optional
        The run's dataset folder (default: the one ``run.json`` names).
    map_spec, up : str, optional
        Name map and up axis of landmark files.
    strip_fields : int
        Fields in the image strips (0: none).
    render : bool
        Render the strips' model images when the run saved none (needs the backend).

    Returns
    -------
    dict
        The content of ``report.json``.
    """
    from ..io.files import atomic_write_text
    from .compare import compare, load_run
    from .digitised import read_digitised
    from .html import page
    from .strips import strip_frames, strip_images

    data = load_run(run, dataset)
    dig = read_digitised(digitised, data.body, data.tracked, map_spec, up)
    rep = None if repeat is None else read_digitised(repeat, data.body, data.tracked, map_spec, up)
    result = compare(data, dig, rep)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    strips, note = strip_images(data, strip_frames(data.frames, strip_fields), out, render=render)
    result = {
        "sources": {"run": str(data.folder), "dataset": str(data.dataset.root), "digitised": dig.source,
                    "kind": dig.kind, "repeat": None if rep is None else rep.source},
        "layout": "table1" if _is_truth(digitised, data.dataset) else "table2",
        "units": "mm for positions and joint centres, deg for angles; time histories in m and deg",
        **result,
        "strips_note": note,
        "settings": _settings(data),
        "versions": software_versions(),
    }  # fmt: skip
    if dig.ik_rms_mm is not None:
        result["ik_residual_rms_mm"] = [float(x) for x in dig.ik_rms_mm]
    result = _finite(result)
    _write_csvs(out, result)
    figures = _figures(out, result, strips)
    atomic_write_text(out / "report.json", json.dumps(result, indent=1))
    atomic_write_text(out / "report.html", page(result, figures))
    return result
