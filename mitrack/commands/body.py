"""``mitrack body --landmarks FILE``: a body scaled to the performer's landmarks.

Segment lengths are the median joint-centre distances over the file's frames; the rest of
the template body (default: the shipped tracking body) is scaled by the rules of
:mod:`mitrack.body.from_landmarks`. The existing route from a measurement file stays
(``tools/derive_body.py``).
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("body", help="a body file scaled to 3D landmarks")
    p.add_argument("--landmarks", required=True, help="landmark file: .trc, .c3d or .csv")
    p.add_argument("--out", required=True, help="body TOML to write")
    p.add_argument("--mass", type=float, default=None, help="total mass, kg (default: the template's densities)")
    p.add_argument("--map", default=None, help="name map: a built-in name (HALPE_26 ...) or a TOML file")
    p.add_argument("--up", choices=("y", "z"), default=None, help="the file's up axis (TRC default y, C3D z)")
    p.add_argument("--template", default=None, help="body to scale (default scenes/bodies/reference-male.toml)")
    p.add_argument("--frames", default=None, metavar="FIRST:STOP", help="frames to measure, STOP excluded")
    p.add_argument("--name", default=None, help="the new body's name (default: the output file's stem)")
    p.add_argument("--smooth-out", default=None,
                   help="also write the template's smooth twin (<template>-smooth.toml) scaled alike: a "
                        "dataset's shading_body for mitrack colours")  # fmt: skip
    return p


def run(args) -> int:
    from pathlib import Path

    import numpy as np

    from ..body.from_landmarks import scale_body, write_body
    from ..body.model import load_body
    from ..io.landmarks import Landmarks
    from .ik import body_landmarks, parse_frames

    lm = body_landmarks(args.landmarks, args.map, args.up)
    chosen = parse_frames(args.frames, lm.frames)
    if chosen is not None:
        rows = np.isin(lm.frames, chosen)
        lm = Landmarks(lm.names, lm.frames[rows], lm.times[rows], np.asarray(lm.xyz)[rows], lm.rate_hz, lm.source)
    template = load_body(args.template) if args.template else None
    twin = _smooth_twin(args.template) if args.smooth_out else None
    out = Path(args.out)
    doc, info = scale_body(lm, template, args.mass, args.name or out.stem)
    write_body(doc, out)
    load_body(out)  # what was written must read back
    print(f"mitrack body: {len(info['lengths'])} lengths measured over {len(lm.frames)} frames, "
          f"{info['mass']:.2f} kg; wrote {out}")  # fmt: skip
    if twin is not None:
        smooth = Path(args.smooth_out)
        write_body(scale_body(lm, twin, args.mass, smooth.stem)[0], smooth)
        load_body(smooth)
        print(f"  and its smooth twin (scaled from {twin.path}): wrote {smooth}")
    if info["unmeasured"]:
        print(f"  not measured (scaled by the median ratio {info['ratio']:.3f} or the shoulder width): "
              f"{', '.join(info['unmeasured'])}")  # fmt: skip
    return 0


def _smooth_twin(template):
    """The template's smooth twin (:func:`mitrack.body.model.smooth_twin_path`), loaded."""
    from ..body.model import default_body_path, load_body, smooth_twin_path
    from ..io.toml import InputError

    path = default_body_path(smooth=True) if template is None else smooth_twin_path(template)
    if not path.is_file():
        raise InputError(f"--smooth-out: the template has no smooth twin {path}")
    return load_body(path)
