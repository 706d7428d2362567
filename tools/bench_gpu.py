#!/usr/bin/env python3
"""The suite's quick part on the CPU and on an NVIDIA GPU, and how far the two runs agree.

A one-shot check for a machine with a GPU (issue 24): the quick cases are synthesised and
tracked once with ``llvm_ad_rgb`` (the reference), then tracked again from the same datasets
with ``cuda_ad_rgb``, each in its own process (``tools/bench_suite.py`` with
``MITRACK_VARIANT``). The JSON gives per case and variant the seconds and renders per field
and the joint-centre error against the truth, and the agreement of the two runs: per variable
the largest difference of the tracked values over the fields (mm or deg), and the fields
whose lost/flagged state differs. The renders are stochastic in both variants, but the
random numbers differ between the backends' kernels, so agreement means within the tracker's
own spread between render seeds (the suite's seeds), not equality.

    python tools/bench_gpu.py --out gpu.json [--work DIR] [--variants llvm_ad_rgb,cuda_ad_rgb]
        [--only CASE,...] [--timeout-s 3000]

Exit code 2 with one line where a variant cannot start (no GPU, no driver) or a case list is
bad; the variants that ran are still written.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent


def read_track(path: Path) -> tuple[dict, dict]:
    """``track.csv`` as ``{column: {frame: value}}`` for the value columns (``*_m``, ``*_deg``
    without the standard errors) and ``{frame: flag}``; a bad cell is an ``InputError`` naming
    the file, line and column (:func:`mitrack.io.files.read_csv_rows`)."""
    from mitrack.io.files import read_csv_rows
    from mitrack.io.validate import parse_integer, parse_number

    header, rows = read_csv_rows(path)
    columns = [c for c in header if c.endswith(("_m", "_deg")) and "_se_" not in c]
    values: dict = {c: {} for c in columns}
    flags: dict = {}
    for line, row in rows:
        frame = parse_integer(row["frame"], f"{path}: line {line}: frame")
        flags[frame] = parse_integer(row.get("flag") or "0", f"{path}: line {line}: flag") != 0
        for c in columns:
            values[c][frame] = parse_number(row[c], f"{path}: line {line}: {c}")
    return values, flags


def agreement(run_a: Path, run_b: Path) -> dict:
    """How far the tracked values of two runs of one dataset agree.

    Returns
    -------
    dict
        ``frames`` (the frames both hold), ``variables``: per column of both ``track.csv``
        files the largest absolute difference over those frames (mm for ``*_m`` columns,
        deg for ``*_deg``), ``worst`` (the column and difference of the largest angle and of
        the largest position difference), and ``flags_differ``: frames flagged in one run
        only.

    Raises
    ------
    ValueError
        The runs share no frame.
    """
    va, fa = read_track(Path(run_a) / "track.csv")
    vb, fb = read_track(Path(run_b) / "track.csv")
    frames = sorted(set(fa) & set(fb))
    if not frames:
        raise ValueError(f"agreement(): {run_a} and {run_b} share no frame")
    diffs = {}
    for name in sorted(set(va) & set(vb)):
        common = [f for f in frames if f in va[name] and f in vb[name]]
        if not common:
            continue
        scale = 1000.0 if name.endswith("_m") else 1.0
        diffs[name] = max(abs(va[name][f] - vb[name][f]) * scale for f in common)
    worst = {}
    for unit, suffix in (("deg", "_deg"), ("mm", "_m")):
        cols = {k: v for k, v in diffs.items() if k.endswith(suffix)}
        if cols:
            k = max(cols, key=cols.get)
            worst[unit] = {"variable": k, "difference": cols[k]}
    return {"frames": frames, "variables": diffs, "worst": worst,
            "flags_differ": [f for f in frames if fa[f] != fb[f]]}  # fmt: skip


def run_variant(variant: str, work: Path, out: Path, only: str | None, timeout_s: float) -> dict:
    """``tools/bench_suite.py --quick`` in a process of its own with ``MITRACK_VARIANT``;
    returns ``{"returncode", "seconds", "stderr_tail"}``."""
    cmd = [sys.executable, str(TOOLS / "bench_suite.py"), "--quick", "--out", str(out), "--work", str(work)]
    if only:
        cmd += ["--only", only]
    env = dict(os.environ, MITRACK_VARIANT=variant)
    t = time.perf_counter()
    try:
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout_s)
        code, err = done.returncode, done.stderr
    except subprocess.TimeoutExpired as exc:
        code, err = 124, f"timed out after {timeout_s:g} s; {exc.stderr or ''}"
    return {"returncode": code, "seconds": time.perf_counter() - t, "stderr_tail": str(err)[-2000:]}


def preflight(variant: str) -> str | None:
    """None where ``variant`` starts in a fresh process (``mitrack.render.backend.init``), else
    the last line of its error."""
    code = f"from mitrack.render import backend; backend.init({variant!r})"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    if done.returncode == 0:
        return None
    return (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]


def _seed_datasets(reference: Path, work: Path) -> None:
    """The reference's datasets and motions in ``work``, so that every variant tracks the
    same images (the suite reuses the datasets a work folder holds)."""
    for sub in ("datasets", "motions"):
        if (reference / sub).is_dir() and not (work / sub).exists():
            shutil.copytree(reference / sub, work / sub)


def compare(docs: dict, works: dict, reference: str) -> dict:
    """Per case of the reference variant's suite JSON: each variant's seconds and renders per
    field and joint-centre RMS, and each other variant's :func:`agreement` with it (or
    ``agreement_error`` where the two runs cannot be compared)."""
    cases = {}
    for key, ref in docs[reference]["cases"].items():
        name, seed = key.rsplit("-seed", 1)
        rec = {}
        for variant, doc in docs.items():
            r = doc["cases"].get(key)
            if r is None:
                continue
            rec[variant] = {"seconds_per_field": r["seconds_per_field"], "renders_per_field": r["renders_per_field"],
                            "joint_centres_rms_mm": r["joint_centres"]["rms_mm"],
                            "lost": r["fields"]["lost"], "flagged": r["fields"]["flagged"]}  # fmt: skip
            if variant != reference:
                runs = [works[v] / "runs" / name / f"seed{seed}" for v in (reference, variant)]
                try:
                    rec[variant]["agreement"] = agreement(*runs)
                except ValueError as exc:  # InputError too; the runs' figures above stay
                    rec[variant]["agreement_error"] = str(exc)
                if ref["seconds_per_field"] and r["seconds_per_field"]:
                    rec[variant]["speed_up"] = ref["seconds_per_field"] / r["seconds_per_field"]
        cases[key] = rec
    return cases


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_gpu.json")
    ap.add_argument("--work", default="gpu-work", help="folder of the variants' suite work folders")
    ap.add_argument("--variants", default="llvm_ad_rgb,cuda_ad_rgb", help="the first is the reference")
    ap.add_argument("--only", default=None, help="comma-separated quick cases to keep")
    ap.add_argument("--timeout-s", type=float, default=3000.0, help="limit per variant (s)")
    args = ap.parse_args(argv)
    variants = args.variants.split(",")
    if len(variants) < 2 or len(set(variants)) != len(variants):
        print(f"bench_gpu: error: --variants: two or more different variants, got {args.variants!r}", file=sys.stderr)
        return 2
    for variant in variants:  # before the reference's long run: can every variant start here?
        why = preflight(variant)
        if why is not None:
            print(f"bench_gpu: error: variant {variant} does not start: {why}", file=sys.stderr)
            return 2
    work, out = Path(args.work), Path(args.out)
    result = {"variants": variants, "reference": variants[0], "runs": {}, "cases": {}}
    docs, works, status = {}, {}, 0
    for variant in variants:
        works[variant] = work / variant
        works[variant].mkdir(parents=True, exist_ok=True)
        if variant != variants[0]:
            _seed_datasets(works[variants[0]], works[variant])
        suite_json = work / f"suite-{variant}.json"
        rec = run_variant(variant, works[variant], suite_json, args.only, args.timeout_s)
        result["runs"][variant] = rec
        if rec["returncode"] == 0 and suite_json.is_file():
            docs[variant] = json.loads(suite_json.read_text())
            result["runs"][variant]["machine"] = docs[variant]["machine"]
            result["runs"][variant]["backend"] = docs[variant]["backend"]
        else:
            last = rec["stderr_tail"].strip().splitlines()[-1:] or ["no output"]
            print(f"bench_gpu: error: variant {variant}: exit {rec['returncode']}: {last[0]}", file=sys.stderr)
            status = 2
            if variant == variants[0]:
                break
    if variants[0] in docs and len(docs) > 1:
        result["cases"] = compare(docs, works, variants[0])
    out.write_text(json.dumps(result, indent=1))
    for key, rec in result["cases"].items():
        for variant, r in rec.items():
            ag = r.get("agreement")
            extra = ""
            if ag:
                extra = "; differs by " + ", ".join(f"{w['difference']:.2f} {u} ({w['variable']})"
                                                    for u, w in ag["worst"].items())  # fmt: skip
                extra += f"; flags differ at {ag['flags_differ']}" if ag["flags_differ"] else ""
            print(f"{key} {variant}: {r['seconds_per_field']:.1f} s, {r['renders_per_field']:.0f} renders per field; "
                  f"joint centres {r['joint_centres_rms_mm']:.1f} mm RMS{extra}")  # fmt: skip
    print(f"wrote {out}")
    return status


if __name__ == "__main__":
    sys.exit(main())
