"""``report.html``: one self-contained page of a comparison report.

Every figure is embedded as a base64 PNG (``data:`` URL) and the styles are inline, so the
page opens from the file system without a server and loads nothing from the network; it
holds no script. Tables give millimetres and degrees (each row says which).
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

__all__ = ["page"]

STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #eee; } td:first-child, th:first-child { text-align: left; }
tr.flagged td { background: #fbe3e0; } .note { color: #555; font-size: 0.9em; }
img { max-width: 100%; display: block; margin: 0.5em 0; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.1em 1em; font-size: 0.9em; }
dt { font-weight: bold; } dd { margin: 0; font-family: monospace; }
"""


def _num(x, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "&ndash;"
    return f"{x:.{digits}f}"


def _table(head: list, rows: list, classes: list | None = None) -> str:
    out = ["<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{classes[k]}"' if classes and classes[k] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    return "\n".join(out) + "</table>"


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _variables(result: dict) -> str:
    """Table 2 (tracked against digitised, precision beside), or Table 1 against a truth."""
    from .evaluate import PAPER_TABLE1

    if not result["variables"]:
        return ('<p class="note">No variable compared: the digitised points were too few in every frame for '
                "inverse kinematics; the joint centres below compare.</p>")  # fmt: skip
    rows = []
    if result["layout"] == "table1":
        head = ["variable", "unit", "range", "max error", "RMS error", "paper: range", "max", "RMS"]
        for name, v in result["variables"].items():
            paper = [f"{x:g}" for x in PAPER_TABLE1[name]] if name in PAPER_TABLE1 else ["&ndash;"] * 3
            rows.append([name, v["unit"], _num(v["range"], 1), _num(v["max"]), _num(v["rms"]), *paper])
        intro = ("The paper's Table 1 layout: tracked minus the synthetic truth; range of the truth. "
                 "Paper: Yeadon, Trewartha &amp; Knight (2004), Table 1.")  # fmt: skip
    else:
        head = ["variable", "unit", "frames", "RMS diff.", "max diff.", "precision RMS", "precision max",
                "RMS diff. (unflagged)", "range"]  # fmt: skip
        for name, v in result["variables"].items():
            rows.append([name, v["unit"], v["frames"], _num(v["rms"]), _num(v["max"]),
                         _num(v.get("precision_rms")), _num(v.get("precision_max")), _num(v["rms_unflagged"]),
                         _num(v["range"], 1)])  # fmt: skip
        intro = ("Tracked minus digitised (mm for positions, deg for angles). Precision: the repeat "
                 "digitisation minus the first (&ndash; without <code>--repeat</code>). "
                 "Unflagged: the fields the run did not flag.")  # fmt: skip
    return f'<p class="note">{intro}</p>' + _table(head, rows)


def _joints(result: dict, figure: Path | None) -> str:
    o = result["joints_overall"]
    rows = [[n, _num(v["rms_mm"]), _num(v["max_mm"]), _num(v.get("precision_rms_mm")),
             _num(v.get("precision_max_mm")), v["frames"]] for n, v in result["joints"].items()]  # fmt: skip
    rows.append(["<b>all</b>", _num(o["rms_mm"]), _num(o["max_mm"]), _num(o.get("precision_rms_mm")),
                 _num(o.get("precision_max_mm")), ""])  # fmt: skip
    head = ["joint centre", "RMS (mm)", "max (mm)", "precision RMS (mm)", "precision max (mm)", "frames"]
    return _table(head, rows) + (_img(figure, "joint-centre differences") if figure else "")


def _left_right(result: dict) -> str:
    out = []
    for key, unit_of in (("variables", lambda n: result["variables"]["l_" + n]["unit"]), ("joints", lambda n: "mm")):
        pairs = result["left_right"][key]
        if not pairs:
            continue
        rows = [[p["name"], unit_of(p["name"]), _num(p["left"]), _num(p["right"]), _num(p["left"] - p["right"]),
                 _num(p.get("left_precision")), _num(p.get("right_precision"))] for p in pairs]  # fmt: skip
        head = [key[:-1], "unit", "left RMS", "right RMS", "left - right", "left precision", "right precision"]
        out.append(_table(head, rows))
    return "\n".join(out) or '<p class="note">No left-right pair among the compared variables.</p>'


def _fields(result: dict) -> str:
    rows, classes = [], []
    for f in result["fields"]:
        rows.append([f["frame"], _num(f["time_s"], 3), "yes" if f["flag"] else "", html.escape(f.get("reason", "")),
                     _num(f["score"], 5), _num(f["joint_rms_mm"])])  # fmt: skip
        classes.append("flagged" if f["flag"] else "")
    flagged = ", ".join(map(str, result["flagged"])) or "none"
    return (f'<p class="note">Flagged fields (lost by the silhouette check, or a score that jumps against its '
            f"neighbours'; the reason as the run gave it): {flagged}; shaded in the time histories, red in the "
            "strips and here.</p>"
            + _table(["field", "time (s)", "flagged", "reason", "score", "joint-centre RMS (mm)"], rows,
                     classes))  # fmt: skip


def _flat(d: dict, prefix: str = "") -> list[tuple[str, str]]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _flat(v, f"{prefix}{k}.")
        else:
            out.append((prefix + str(k), str(v)))
    return out


def _dl(pairs) -> str:
    return "<dl>" + "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in pairs) + "</dl>"


def page(result: dict, figures: dict) -> str:
    """The HTML text of ``report.html``.

    Parameters
    ----------
    result : dict
        The report's numbers (:func:`mitrack.report.comparison.write_report`'s ``report.json``).
    figures : dict
        ``{"histories": Path, "joints": Path, "strips": {camera: Path}}`` (PNG files; a
        missing one is left out).
    """
    src = result["sources"]
    title = f"mitrack report: {html.escape(Path(src['run']).name)} against {html.escape(Path(src['digitised']).name)}"
    about = [("run", src["run"]), ("dataset", src["dataset"]), ("digitised", f"{src['digitised']} ({src['kind']})"),
             ("repeat", src.get("repeat") or "none"), ("frames compared", f"{result['frames']} of "
             f"{result['frames_run']} tracked")]  # fmt: skip
    parts = [f"<h1>{title}</h1>", _dl(about)]
    parts += ["<h2>Variables</h2>", _variables(result)]
    parts += ["<h2>Joint centres</h2>", '<p class="note">Distance of the tracked joint centre from the digitised '
              "one (mm, lab frame).</p>", _joints(result, figures.get("joints"))]  # fmt: skip
    parts += ["<h2>Left and right</h2>", _left_right(result)]
    if figures.get("histories"):
        parts += [
            "<h2>Time histories</h2>",
            '<p class="note">Tracked (line), digitised (dots), repeat (crosses); '
            "metres and degrees; flagged fields shaded.</p>",
            _img(figures["histories"], "time histories"),
        ]
    parts += ["<h2>Image strips</h2>", f'<p class="note">Video, model, video through the model\'s mask. '
              f"{html.escape(result['strips_note'])}</p>"]  # fmt: skip
    parts += [_img(p, f"strip of camera {cam}") for cam, p in figures.get("strips", {}).items()]
    parts += ["<h2>Fields</h2>", _fields(result)]
    parts += ["<h2>Settings</h2>", _dl(_flat(result["settings"]))]
    parts += ["<h2>Software</h2>", _dl(_flat(result["versions"]))]
    body = "\n".join(parts)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
            f"<style>{STYLE}</style></head>\n<body>\n{body}\n</body></html>\n")  # fmt: skip
