"""``mitrack colours``: the body's part colours (and the cameras' gains) sampled from a dataset.

At the dataset's initial pose (with ``--run``, at a tracking run's poses of those fields), over
its first fields and every camera, each part's
reflectance is the robust median of the target over a white-body render of the scene's
lights through the part's label mask (:mod:`mitrack.score.photometric`). The white body is
the dataset's ``shading_body`` (a smooth twin of the tracking body) where it names one, or
``--shading-body``; else the tracking body itself. Writes a body file
with those colours, prints the cameras' disagreement per part as CIEDE2000 and, unless
``--gains none``, fits per-camera, per-channel gains first and can write them into a copy of
the scene (``--scene-out``): from the floor the cameras' background plates share
(:mod:`mitrack.score.floorgains`) where the dataset has a plate for every camera and the
scene a floor, else together with the colours through the body's mask
(:func:`mitrack.score.photometric.fit_photometry`). See ``docs/room.md``.
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("colours", help="body part colours and camera gains sampled from a dataset's first fields")
    p.add_argument("dataset", help="dataset folder (or its dataset.toml)")
    p.add_argument("--out", required=True, help="body file (TOML) to write: the dataset's body with sampled colours")
    p.add_argument("--fields", type=int, default=1,
                   help="first fields to sample, at the initial pose or at --run's poses (default 1)")  # fmt: skip
    p.add_argument("--run", default=None,
                   help="a tracking run of this dataset: sample each field at its tracked pose (flagged fields "
                        "left out) instead of the initial pose")  # fmt: skip
    p.add_argument("--scale", type=float, default=None, help="render scale (default: the scene's)")
    p.add_argument("--spp", type=int, default=64, help="samples per pixel of the white-body renders")
    p.add_argument("--min-pixels", type=int, default=30,
                   help="fewest pixels over all cameras for a part's colour; others keep the file's")  # fmt: skip
    p.add_argument("--gains", choices=("auto", "floor", "body", "none"), default="auto",
                   help="camera gains from the plates' floor (floor), through the body's mask with the colours "
                        "(body), or none fitted (none: the scene's kept); auto: floor where every camera has "
                        "a plate and the scene a floor, else body (default)")  # fmt: skip
    p.add_argument("--shading-body", default=None,
                   help="smooth body posed like the tracking body whose renders give the shading "
                        "(default: the dataset's shading_body, else the tracking body)")  # fmt: skip
    p.add_argument("--scene-out", default=None, help="write the scene with the fitted channel_gains here")
    return p


def _check(args, n_frames: int) -> None:
    from ..io.toml import InputError

    if not 1 <= args.fields <= n_frames:
        raise InputError(f"--fields: must be in 1..{n_frames} (the dataset's frames), got {args.fields}")
    if args.scale is not None and not 0 < args.scale <= 4:
        raise InputError(f"--scale: must be in (0, 4], got {args.scale!r}")
    if args.spp < 1 or args.min_pixels < 1:
        raise InputError(f"--spp and --min-pixels: must be integers >= 1, got {args.spp} and {args.min_pixels}")
    if args.scene_out and args.gains == "none":
        raise InputError("--scene-out: there are no gains to write with --gains none")


def _poses(args, ds, body) -> list:
    """(frame, pose) of the fields to sample: the first ``--fields`` frames at the initial
    pose, or with ``--run`` at the run's tracked poses, those the run flagged left out."""
    from pathlib import Path

    from ..io.toml import InputError
    from ..report.suite import tracked_poses

    frames = [int(f) for f in ds.frames[: args.fields]]
    if args.run is None:
        q0 = ds.initial_q(body)
        return [(f, q0) for f in frames]
    path = Path(args.run) / "track.csv"
    if not path.is_file():
        raise InputError(f"--run: {args.run}: no track.csv there")
    tracked, q, flags = tracked_poses(path, body.variables)
    by_frame = {int(f): (x, bool(fl)) for f, x, fl in zip(tracked, q, flags)}
    out = [(f, by_frame[f][0]) for f in frames if f in by_frame and not by_frame[f][1]]
    if not out:
        raise InputError(f"--run: {path} holds no unflagged field among the dataset's first {args.fields} "
                         f"(frames {frames[0]}..{frames[-1]})")  # fmt: skip
    return out


def _shading_body(args, ds, body):
    """The body of ``--shading-body`` (checked to pose like ``body``), else the dataset's
    ``shading_body``; None: the tracking body shades."""
    from ..body.model import load_body
    from ..data.dataset_fields import check_shading_body

    if args.shading_body is None:
        return ds.load_shading_body()
    shading = load_body(args.shading_body)
    check_shading_body(shading, body, "--shading-body")
    return shading


def _foreground(ds, scene, frames, fields):
    """Per field (of ``frames``) and camera, the target's performer pixels against the camera's
    plate (None where it has none); None for a dataset without plates."""
    from ..score.plate import body_mask

    if not ds.plates:
        return None
    out = []
    for f, (_, targets) in zip(frames, fields):
        plates = [ds.plate(c, cam.size, int(f)) for c, cam in enumerate(scene.cameras)]
        out.append([None if p is None else body_mask(t, p) for t, p in zip(targets, plates)])
    return out


def _gains_source(args, ds, scene, frame: int):
    """Where the gains come from (``none``, ``floor`` or ``body``) and, for ``floor``, the
    gains relative to the scene's (n_cameras, 3) (:mod:`mitrack.score.floorgains`); the
    choice and the floor's figures are printed. ``--gains auto`` takes the floor where every
    camera has a plate and the scene a floor the plates share, else the body's mask."""
    import numpy as np

    from ..io.toml import InputError
    from ..score.floorgains import floor_gains

    if args.gains in ("none", "body"):
        return args.gains, None
    floor = next((s for s in scene.spec.surfaces if s.name == "floor"), None)
    plates = [ds.plate(c, cam.size, frame) for c, cam in enumerate(scene.cameras)] if ds.plates else []
    why = ("the dataset has no plate for every camera" if len(plates) < 2 or any(p is None for p in plates)
           else "the scene has no [environment.floor]" if floor is None else None)  # fmt: skip
    if why is None:
        try:
            fit = floor_gains(plates, scene.cameras, floor)
        except ValueError as e:
            why = str(e)
    if why is not None:
        if args.gains == "floor":
            raise InputError(f"--gains floor: {ds.root}: {why}")
        print(f"gains through the body's mask: {why}")
        return "body", None
    total = fit.gains / np.asarray(scene.spec.camera_gains, float)  # the plates carry the cameras' whole gains
    print(f"gains from the floor of the plates: {fit.cells.min()}-{fit.cells.max()} shared cells per camera, "
          f"spread {100 * fit.spread.max():.1f} % at most")  # fmt: skip
    return "floor", total / np.exp(np.log(total).mean(0))


def report(sample, camera_names, min_pixels: int) -> str:
    """The per-part table: pixels per camera, linear RGB reflectance, CIEDE2000 between cameras."""
    lines = [f"{'part':<22} {'pixels':>{7 * len(camera_names)}}  {'reflectance (linear RGB)':<26} dE2000"]
    seen = sample.seen(min_pixels)
    for p, name in enumerate(sample.part_names):
        px = " ".join(f"{int(n):6d}" for n in sample.pixels[:, p])
        rgb = "  ".join(f"{v:6.3f}" for v in sample.reflectance[p]) if seen[p] else "(too few pixels: kept)"
        de = sample.delta_e[p]
        lines.append(f"{name:<22} {px}  {rgb:<26} {'' if de != de else f'{de:6.2f}'}")  # NaN: no camera
    return "\n".join(lines)


def run(args) -> int:
    import numpy as np

    from ..data.dataset import Dataset
    from ..render import backend
    from ..render.renderer import Renderer
    from ..render.scene import Scene
    from ..render.scene_file import write_channel_gains
    from ..score.photometric import fit_photometry, sample_colours, write_body_colours

    backend.init(args.variant)
    ds = Dataset.load(args.dataset)
    _check(args, len(ds.frames))
    spec, body = ds.load_scene(), ds.load_body()
    scene = Scene(spec, body, scale=args.scale)
    poses = _poses(args, ds, body)
    fields = [(q, [ds.target(f, c, size=cam.size) for c, cam in enumerate(scene.cameras)]) for f, q in poses]
    renderer = Renderer(scene)
    shading_body = _shading_body(args, ds, body)
    shader = None if shading_body is None else Renderer(Scene(spec, shading_body, scale=args.scale))
    foreground = _foreground(ds, scene, [f for f, _ in poses], fields)
    pixels = "pixels of the performer only (plates)" if foreground else "no plates: every pixel of a part"
    where = f"the tracked poses of {args.run}" if args.run else "the initial pose"
    print(f"shading from {(shading_body or body).path}; {pixels}; {len(poses)} field(s) at {where}")
    names = [c.name for c in spec.cameras]
    kw = dict(spp=args.spp, min_pixels=args.min_pixels, shading_renderer=shader, foreground=foreground)
    source, gains = _gains_source(args, ds, scene, int(poses[0][0]))
    if source == "none":
        sample = sample_colours(renderer, fields, **kw)
    elif source == "floor":
        sample = sample_colours(renderer, fields, gains=gains, **kw)
    else:
        fit = fit_photometry(renderer, fields, **kw)
        sample, gains = fit.after, fit.gains
        print(f"median dE2000 between cameras: {np.nanmedian(fit.before.delta_e):.2f} without gains, "
              f"{np.nanmedian(fit.after.delta_e):.2f} with")  # fmt: skip
    if gains is not None:
        print("camera gains (relative, per channel R G B; multiply the scene's channel_gains):")
        for name, g in zip(names, gains):
            print(f"  {name:<16} " + " ".join(f"{v:.4f}" for v in g))
        if args.scene_out:
            print(f"wrote {write_channel_gains(ds.scene_path, gains, args.scene_out)}")
    print(report(sample, names, args.min_pixels))
    colours = np.where(sample.seen(args.min_pixels)[:, None], sample.reflectance, np.nan)
    note = f"(colours sampled by mitrack colours from {len(poses)} field(s) of {ds.root.name} at {where})"
    print(f"wrote {write_body_colours(ds.body_path, colours, args.out, note)}")
    return 0
