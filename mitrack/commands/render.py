"""``mitrack render``: model images, masks and target-through-mask images of a pose."""

from __future__ import annotations

import time
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("render", help="render a pose in every camera of a scene")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--body", default=None, help="body file (default: reference-male)")
    p.add_argument(
        "--pose", default=None, help="pose CSV: a motion file (frame,time_s,NAME_m|NAME_deg; docs/formats.md)"
    )
    p.add_argument("--row", type=int, default=0, help="row of the pose CSV to render")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--scale", type=float, default=None, help="resolution relative to the cameras")
    p.add_argument("--spp", type=int, default=None, help="samples per pixel")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--target", default=None,
                   help="target image pattern with {camera}, for target-through-mask images")  # fmt: skip
    p.add_argument("--transfer", default="sRGB", choices=("sRGB", "BT.709", "linear"))
    return p


def run(args) -> int:
    import numpy as np

    from ..body.model import default_body_path, load_body
    from ..data.motion import read_motion_csv
    from ..io.colour import decode
    from ..io.files import encode_srgb8, read_image, write_npy, write_png
    from ..io.toml import InputError
    from ..render import backend
    from ..render.renderer import Renderer, through_mask
    from ..render.scene import Scene, load_scene

    backend.init(args.variant)
    spec = load_scene(args.scene)
    body = load_body(args.body or default_body_path())
    q = body.variables.zeros()
    if args.pose:
        poses = read_motion_csv(args.pose, body).q
        if not 0 <= args.row < len(poses):
            raise InputError(f"{args.pose}: --row {args.row} out of range (0..{len(poses) - 1})")
        q = poses[args.row]
    if args.scale is not None and not 0 < args.scale <= 4:
        raise InputError(f"--scale: must be in (0, 4], got {args.scale!r}")
    if args.spp is not None and args.spp < 1:
        raise InputError(f"--spp: must be an integer >= 1, got {args.spp}")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed: must be an integer >= 0, got {args.seed}")
    targets = {}
    if args.target:  # every target image read before anything is rendered or written
        from ..io.images import check_image

        for cam in spec.cameras:
            try:
                path = args.target.format(camera=cam.name)
            except (KeyError, IndexError, ValueError) as exc:
                raise InputError(f"--target {args.target!r}: only {{camera}} may appear ({exc!r})") from None
            check_image(path)
            targets[cam.name] = path
    scene = Scene(spec, body, scale=args.scale)
    scene.set_pose(q)
    renderer = Renderer(scene)
    out = Path(args.out)
    t0 = time.perf_counter()
    for c, cam in enumerate(scene.cameras):
        img = renderer.image(c, spp=args.spp, seed=args.seed)
        labels = renderer.labels(c)
        mask = labels >= 0
        write_png(out / f"model_{cam.name}.png", encode_srgb8(img))
        write_npy(out / f"model_{cam.name}.npy", img)
        write_png(out / f"mask_{cam.name}.png", (mask * 255).astype(np.uint8))
        write_npy(out / f"labels_{cam.name}.npy", labels)
        if args.target:
            import cv2

            tgt = decode(read_image(targets[cam.name]), args.transfer)
            if tgt.shape[:2] != img.shape[:2]:
                tgt = cv2.resize(tgt, img.shape[1::-1], interpolation=cv2.INTER_AREA)
            write_png(out / f"through_mask_{cam.name}.png", encode_srgb8(through_mask(tgt, mask)))
        print(f"{cam.name}: {cam.size[0]}x{cam.size[1]}, body covers {int(mask.sum())} px")
    print(f"rendered {len(scene.cameras)} views in {time.perf_counter() - t0:.2f} s -> {out}")
    return 0
