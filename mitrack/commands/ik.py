"""``mitrack ik``: pose variables of every frame from a 3D landmark file (inverse kinematics).

Writes the motion CSV (``docs/formats.md``, *Motion files*) of the solved frames and, beside
it, ``<stem>-residuals.csv``: ``frame,time_s,ok,NAME_residual_mm,...`` for every frame (a
frame with too few landmarks has ``ok`` 0 and empty residuals; it is left out of the motion
file, which the motion reader must read back). Method: :mod:`mitrack.body.ik`.
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("ik", help="pose variables from 3D landmarks (inverse kinematics)")
    p.add_argument("landmarks", help="landmark file: .trc, .c3d or .csv")
    p.add_argument("--body", required=True, help="body file (e.g. one written by mitrack body --landmarks)")
    p.add_argument("--out", required=True, help="motion CSV to write (residuals go to <stem>-residuals.csv)")
    p.add_argument("--frames", default=None, metavar="FIRST:STOP", help="frame numbers to solve, STOP excluded")
    p.add_argument("--map", default=None, help="name map: a built-in name (HALPE_26 ...) or a TOML file "
                   "(default: none if the file names body points, else the first built-in map that fits)")  # fmt: skip
    p.add_argument("--up", choices=("y", "z"), default=None,
                   help="the file's up axis (TRC default y, as Pose2Sim writes; C3D default z)")  # fmt: skip
    return p


def parse_frames(spec: str | None, frames) -> list | None:
    """``FIRST:STOP`` -> the landmark frame numbers ``FIRST <= f < STOP`` (None: all)."""
    from ..io.toml import InputError

    if spec is None:
        return None
    parts = spec.split(":")
    try:
        first, stop = (int(p) for p in parts) if len(parts) == 2 else (None, None)
    except ValueError:
        first = stop = None
    if first is None or stop <= first:
        raise InputError(f"--frames: expected FIRST:STOP with integers FIRST < STOP, got {spec!r}")
    chosen = [int(f) for f in frames if first <= int(f) < stop]
    if not chosen:
        raise InputError(f"--frames {spec}: no frame of the file lies in it (frames {int(frames[0])}.."
                         f"{int(frames[-1])})")  # fmt: skip
    return chosen


def body_landmarks(path: str, map_spec: str | None, up: str | None):
    """Read a landmark file and name its points as the body's (through a name map if needed;
    :func:`mitrack.body.landmark_names.read_body_landmarks`)."""
    from ..body.landmark_names import read_body_landmarks

    return read_body_landmarks(path, map_spec, up)


def residual_csv_text(result) -> str:
    """``frame,time_s,ok,NAME_residual_mm,...`` of an :class:`~mitrack.body.ik.IKResult`."""
    import csv
    import io

    import numpy as np

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["frame", "time_s", "ok"] + [f"{n}_residual_mm" for n in result.names])
    for f, t, ok, row in zip(result.frames, result.times, result.ok, result.residual_mm, strict=True):
        w.writerow([int(f), f"{float(t):.9g}", int(ok)] + ["" if not np.isfinite(v) else f"{v:.6g}" for v in row])
    return buf.getvalue()


def run(args) -> int:
    from pathlib import Path

    import numpy as np

    from ..body.ik import solve_ik
    from ..body.model import load_body
    from ..data.motion import Motion
    from ..io.files import atomic_write_text
    from ..io.toml import InputError

    body = load_body(args.body)
    lm = body_landmarks(args.landmarks, args.map, args.up)
    result = solve_ik(body, lm, frames=parse_frames(args.frames, lm.frames))
    if not result.ok.any():
        raise InputError(f"{args.landmarks}: no usable frame ({result.reason[0]})")
    keep = np.flatnonzero(result.ok)
    out = Path(args.out)
    Motion(out.stem, body.variables, result.frames[keep], result.times[keep], result.q[keep]).write_csv(out)
    res_path = out.with_name(out.stem + "-residuals.csv")
    atomic_write_text(res_path, residual_csv_text(result))
    rms = result.rms_mm()[keep]
    print(f"mitrack ik: {len(keep)} of {len(result.frames)} frames solved, residual RMS median "
          f"{np.median(rms):.1f} mm, worst frame {np.max(rms):.1f} mm; wrote {out} and {res_path}")  # fmt: skip
    for f, why in zip(result.frames, result.reason, strict=True):
        if why:
            print(f"  frame {int(f)} not solved: {why}")
    return 0
