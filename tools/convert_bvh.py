#!/usr/bin/env python3
"""Convert frames of a BVH motion-capture file to a motion CSV of the body's pose variables.

The logic is :func:`mitrack.data.mocap.convert_bvh` (BVH forward kinematics, a name map, a
body scaled to the performer, inverse kinematics, the poses put on the smooth truth body and
placed in the flight volume). Writes the motion CSV (``docs/formats.md``, *Motion files*) and,
beside it, ``<stem>-residuals.csv`` (the inverse-kinematics residual of every landmark and
frame, mm, as ``mitrack ik`` writes it), and prints the residuals per landmark, the mass
centre's fall during flight (a check of the rate) and whether the poses keep to the
variables' bounds. Bad input: one line on stderr, exit code 2.

    python tools/convert_bvh.py FILE.bvh --frames FIRST:STOP --out MOTION.csv [--rate HZ]
        [--field-rate HZ] [--metres-per-unit M] [--up y|z] [--map CMU_BVH|MAP.toml]
        [--centre X,Y] [--clearance M]
"""

from __future__ import annotations

import argparse
import os
import sys

# Inverse kinematics solves small least-squares problems: BLAS threads only compete for the
# cores (scipy's SVD of a 100 x 60 Jacobian ran 60 times slower with them on a loaded machine).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv=None) -> int:
    from mitrack.io.bvh import CMU_METRES_PER_UNIT

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bvh", help="BVH file")
    ap.add_argument("--frames", default=None, metavar="FIRST:STOP",
                    help="frame numbers of the file (0 = first frame line), STOP excluded; default all")  # fmt: skip
    ap.add_argument("--out", required=True, help="motion CSV to write")
    ap.add_argument("--rate", type=float, default=None, help="the capture's frames per second "
                    "(default: the file's Frame Time; the CMU files state 120 for every trial)")  # fmt: skip
    ap.add_argument("--field-rate", type=float, default=None, metavar="HZ",
                    help="fields per second of the motion: the joint positions are resampled before "
                    "inverse kinematics (default: the file's frames)")  # fmt: skip
    ap.add_argument("--metres-per-unit", type=float, default=CMU_METRES_PER_UNIT,
                    help="length of a file unit in metres (default: the CMU files' 0.45 inch)")  # fmt: skip
    ap.add_argument("--up", choices=("y", "z"), default="y", help="the file's up axis (default y)")
    ap.add_argument("--map", default="CMU_BVH", help="name map: built-in name or TOML file (default CMU_BVH)")
    ap.add_argument("--clearance", type=float, default=None, metavar="M",
                    help="height of the body's lowest point over the motion above the floor (default 0.005 m; "
                    "the suite's motions use 0.3 to stay inside views that frame a flight volume)")  # fmt: skip
    ap.add_argument("--centre", default="0.5,0", metavar="X,Y",
                    help="lab x,y (m) of the pelvis path's mid-range (default 0.5,0: the studios' middle)")  # fmt: skip
    args = ap.parse_args(argv)

    from mitrack.io.errors import InputError

    try:
        return _run(args)
    except InputError as exc:
        print(f"convert_bvh: {exc}", file=sys.stderr)
        return 2


def _run(args) -> int:
    from pathlib import Path

    import numpy as np

    from mitrack.commands.ik import residual_csv_text
    from mitrack.data.mocap import CLEARANCE, convert_bvh
    from mitrack.io.errors import InputError
    from mitrack.io.files import atomic_write_text

    frames = None
    if args.frames is not None:
        parts = args.frames.split(":")
        if len(parts) != 2 or not all(p.strip().lstrip("-").isdigit() for p in parts) or int(parts[1]) <= int(parts[0]):
            raise InputError(f"--frames: expected FIRST:STOP with integers FIRST < STOP, got {args.frames!r}")
        frames = range(int(parts[0]), int(parts[1]))
    try:
        centre = tuple(float(v) for v in args.centre.split(","))
    except ValueError:
        centre = ()
    if len(centre) != 2 or not all(np.isfinite(centre)):
        raise InputError(f"--centre: expected X,Y (metres), got {args.centre!r}")
    out = Path(args.out)
    if args.field_rate is not None and not (np.isfinite(args.field_rate) and args.field_rate > 0):
        raise InputError(f"--field-rate: expected a positive number of fields per second, got {args.field_rate!r}")
    if args.clearance is not None and not (np.isfinite(args.clearance) and args.clearance >= 0):
        raise InputError(f"--clearance: expected a height >= 0 (metres), got {args.clearance!r}")
    conv = convert_bvh(args.bvh, frames, args.rate, args.metres_per_unit, args.up, args.map, centre_xy=centre,
                       clearance=CLEARANCE if args.clearance is None else args.clearance,
                       field_rate=args.field_rate, name=out.stem)  # fmt: skip
    conv.motion.write_csv(out)
    res_path = out.with_name(out.stem + "-residuals.csv")
    atomic_write_text(res_path, residual_csv_text(conv.ik))

    ik, m = conv.ik, conv.motion
    per = np.sqrt(np.nanmean(ik.residual_mm**2, axis=0))
    print(f"convert_bvh: {len(m.frames)} frames at {1 / np.median(np.diff(m.times)):.4g} Hz "
          f"({m.times[-1]:.3f} s); wrote {out} and {res_path}")  # fmt: skip
    print(f"  IK residual RMS {np.sqrt(np.nanmean(ik.residual_mm**2)):.1f} mm (worst frame "
          f"{np.nanmax(ik.rms_mm()):.1f} mm); per landmark (mm): "
          + ", ".join(f"{n} {v:.1f}" for n, v in zip(ik.names, per, strict=True)))  # fmt: skip
    g = conv.gravity
    print(f"  mass centre in flight: {'no airborne frames' if g is None else f'falls at {g:.2f} m/s^2'}")
    lo, hi = m.variables.lower, m.variables.upper
    outside = [v.name for k, v in enumerate(m.variables) if np.any(m.q[:, k] < lo[k]) or np.any(m.q[:, k] > hi[k])]
    print(f"  bounds: {'every pose inside' if not outside else 'outside: ' + ', '.join(outside)}")
    print(f"  pelvis shifted by {np.round(conv.shift, 3).tolist()} m; moving variables {len(m.moving())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
