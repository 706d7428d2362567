"""``mitrack synth``: a synthetic dataset with known truth from a motion and a scene.

Example::

    mitrack synth --motion half-twist --scene scenes/synthetic-3view.toml --out runs/ht

Renders every frame of the motion (a preset: half-twist, star-jump, piked, twisting; or a
motion CSV) from every camera of the scene with the smooth *truth* body, path-traced with
the scene's lamps and shadows, encodes like a camera (8-bit PNG, sRGB or BT.709, optional
Gaussian noise) and writes a dataset folder: ``dataset.toml``, ``cam<name>/<frame>.png``,
``truth.csv`` and ``contact_sheet.png`` (format: docs/formats.md). An interrupted run
resumes when repeated with the same arguments.
"""

from __future__ import annotations


def add_parser(sub):
    from ..data.presets import PRESETS

    p = sub.add_parser("synth", help="render a synthetic dataset with known truth",
                       description=__doc__.split("\n\n")[0])  # fmt: skip
    p.add_argument(
        "--motion", required=True, metavar="PRESET|MOTION.csv", help=f"preset ({', '.join(PRESETS)}) or motion CSV file"
    )
    p.add_argument("--scene", required=True, metavar="SCENE.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="dataset folder to write")
    p.add_argument(
        "--body-truth",
        default=None,
        metavar="BODY.toml",
        help="body that renders the images (default: reference-male-smooth)",
    )
    p.add_argument(
        "--body-track", default=None, metavar="BODY.toml", help="body the tracker should use (default: reference-male)"
    )
    p.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    p.add_argument(
        "--scale", type=float, default=1.0, help="image size relative to the scene's cameras (default 1: full size)"
    )
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="SIGMA",
        help="Gaussian noise std. dev., fraction of full scale (default 0)",
    )
    p.add_argument(
        "--noise-space",
        choices=("encoded", "linear"),
        default="encoded",
        help="add noise to encoded values (default) or to linear radiance",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of renders and noise")
    p.add_argument(
        "--transfer",
        choices=("sRGB", "BT.709"),
        default="sRGB",
        help="camera encoding curve of the 8-bit images (default sRGB)",
    )
    p.add_argument(
        "--frames", default=None, metavar="FIRST:STOP", help="frame numbers to render, STOP excluded (e.g. 0:3)"
    )
    p.add_argument(
        "--allow-out-of-view",
        action="store_true",
        help="warn instead of failing when the body leaves a view or the floor",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    from ..data.synth import SynthSettings, parse_frames, synthesise
    from ..render import backend

    frames = parse_frames(args.frames)
    settings = SynthSettings(spp=args.spp, scale=args.scale, noise=args.noise,
                             noise_space=args.noise_space, seed=args.seed,
                             transfer=args.transfer)  # fmt: skip
    backend.init(args.variant)
    rep = synthesise(args.motion, args.scene, args.out, args.body_truth, args.body_track,
                     settings, frames, progress=not args.no_progress,
                     allow_out_of_view=args.allow_out_of_view)  # fmt: skip
    ds = rep.dataset
    print(
        f"dataset: {ds.root / 'dataset.toml'} ({ds.n_frames} frames x {len(ds.cameras)} "
        f"cameras, {ds.image_sizes[0][0]}x{ds.image_sizes[0][1]}, {ds.transfer})"
    )
    timing = f"; {rep.seconds_per_frame:.2f} s per rendered frame" if rep.rendered else ""
    print(f"rendered {rep.rendered} images, kept {rep.skipped}{timing}")
    print(
        f"silhouette IoU truth vs tracking body: mean {ds.synthesis['iou_mean']:.3f}, min {ds.synthesis['iou_min']:.3f}"
    )
    print(f"contact sheet: {rep.contact_sheet}")
    return 0
