#!/usr/bin/env python3
"""AD derivative of the score next to a central finite difference, per variable kind.

On the tiny test scene: the target is the tracking body rendered at a reference pose; the
derivatives are taken at a perturbed pose, with one AD integrator (``--integrator``:
``direct_projective`` with ``guiding = none``, ``prb_projective`` or the tracker's
``studio_projective``) for the target, the AD pass and the finite differences alike, at a
common seed (:mod:`mitrack.score.gradcheck`). ``ad`` is plain AD; ``ad_sign`` takes the
signs of the L1 terms from a 256-spp forward render. Prints a table and optionally writes JSON.

With ``--dataset``, the tracker's own objective instead: a field of a dataset with known
truth, its windows and crops at ``--scale``, the tracked variables one first-pass increment
(random signs) from the truth, the tracker's AD (``studio_projective``) against its central
finite differences (``fd_step``): per-variable ratios, the cosine between the two
gradients and seconds per gradient.

    python tools/check_gradients.py [--region full|masked] [--integrator NAME] [--json out.json]
    python tools/check_gradients.py --dataset DIR [--frame 5] [--scale 0.25] [--ad-spp 4,8]
"""

from __future__ import annotations

import argparse
import json
import time


def tracker_check(dataset: str, frame: int, scale: float, ad_spp) -> dict:
    """AD against finite differences on the tracker's objective (see the module notes)."""
    import numpy as np

    from mitrack import optimise as opt
    from mitrack.data.dataset import Dataset
    from mitrack.render import backend
    from mitrack.track.run import TrackConfig, Tracker

    backend.init()
    ds = Dataset.load(dataset)
    cfg = TrackConfig()
    tr = Tracker(ds, cfg, log=lambda line: None)
    idx = tr.tracked
    truth = np.array(ds.truth(tr.body).q[frame], float)
    q = truth.copy()
    q[idx] += np.random.default_rng(frame).choice([-1.0, 1.0], len(idx)) * tr.base_steps[idx]
    obj = tr.objective(frame, scale, None, truth)
    steps = tr.base_steps[idx]  # gradients compared in increment units
    t = time.perf_counter()
    fd = opt.fd_gradient(obj.value, q, idx, cfg.fd.step * steps, 3)
    out = {"frame": frame, "scale": scale, "fd_seconds": time.perf_counter() - t,
           "names": [tr.V.variables[i].name for i in idx], "fd": fd.tolist(), "ad": {}}  # fmt: skip
    for spp in ad_spp:
        obj.gradient_ad(q, idx, seed=2, spp=spp)  # compiles the kernels of this size and spp
        t = time.perf_counter()
        _, ad = obj.gradient_ad(q, idx, seed=3, spp=spp)
        cos = float((ad * steps) @ (fd * steps) / np.linalg.norm(ad * steps) / np.linalg.norm(fd * steps))
        out["ad"][spp] = {"seconds": time.perf_counter() - t, "cosine": cos, "grad": ad.tolist()}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--region", default="full", choices=("full", "masked"))
    ap.add_argument("--integrator", default="direct_projective",
                    choices=("direct_projective", "prb_projective", "studio_projective"))  # fmt: skip
    ap.add_argument("--json", default=None)
    ap.add_argument("--dataset", default=None, help="check the tracker's objective on this dataset")
    ap.add_argument("--frame", type=int, default=5)
    ap.add_argument("--scale", type=float, default=0.25)
    ap.add_argument("--ad-spp", default="4,8")
    args = ap.parse_args(argv)

    if args.dataset:
        res = tracker_check(args.dataset, args.frame, args.scale, [int(x) for x in args.ad_spp.split(",")])
        print(f"{args.dataset} frame {args.frame}, scale {args.scale}: central FD {res['fd_seconds']:.2f} s")
        for spp, r in res["ad"].items():
            print(f"AD {spp} spp: {r['seconds']:.2f} s per gradient, cosine with FD {r['cosine']:.3f}")
            for name, a, f in zip(res["names"], r["grad"], res["fd"]):
                print(f"    {name:20s} AD/FD {a / f if f else float('nan'):6.2f}")
        if args.json:
            with open(args.json, "w") as f:
                json.dump(res, f, indent=2)
        return

    from mitrack.render import backend

    backend.init()
    from mitrack.score.gradcheck import tiny_gradient_table

    t0 = time.perf_counter()
    rows = tiny_gradient_table(args.region, args.integrator)
    print(f"score region: {args.region}; integrator {args.integrator}; tiny-test scene, 2 views 120x90;"
          " AD spp 32, signs 256 spp, FD 128 spp at a common seed")  # fmt: skip
    print(f"{'variable':20s} {'kind':12s} {'AD':>11s} {'AD(sign)':>11s} {'FD':>11s} {'ratio':>6s}")
    for r in rows:
        print(f"{r['name']:20s} {r['kind']:12s} {r['ad']:11.4g} {r['ad_sign']:11.4g} {r['fd']:11.4g} {r['ratio']:6.2f}")
    print("(derivatives per metre or per radian; ratio = AD(sign) / FD)")
    print(f"{time.perf_counter() - t0:.1f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"region": args.region, "integrator": args.integrator, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
