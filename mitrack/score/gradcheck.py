"""AD derivatives of the score next to central finite differences, on the tiny test scene.

:func:`tiny_objective` builds the check's objective: the target is the tracking body
rendered at :data:`REFERENCE` on ``scenes/tiny-test.toml`` (2 views, 120 x 90 px), and the
derivatives are taken at that pose moved by :data:`OFFSET`, with one AD integrator for the
target, the AD pass and the finite differences alike. :func:`tiny_gradient_table` gives the
per-variable table of :func:`gradient_table` for it, with
:data:`FD_STEPS`; ``tools/check_gradients.py`` prints it, and the tests hold it to
:data:`AD_RATIO_BAND`. The backend must be initialised first
(:func:`mitrack.render.backend.init`).
"""

from __future__ import annotations

import math

import numpy as np

#: Variables of the check's table, one or more of each kind.
NAMES = ["pelvis_vertical", "pelvis_ap", "somersault", "twist", "l_arm_abduction", "r_thigh_elevation"]
#: The target's pose, display units (metres, degrees); other variables 0.
REFERENCE = {"pelvis_vertical": 1.0, "somersault": 10.0, "l_arm_abduction": 60.0,
             "r_arm_abduction": 30.0, "r_thigh_elevation": 20.0}  # fmt: skip
#: How far from :data:`REFERENCE` the derivatives are taken, display units (metres, degrees).
OFFSET = {"pelvis_vertical": 0.02, "pelvis_ap": -0.015, "somersault": 4.0, "twist": 5.0,
          "l_arm_abduction": 6.0, "r_thigh_elevation": -5.0}  # fmt: skip
#: Central finite-difference steps by variable kind, internal units (2 mm, 1 deg).
FD_STEPS = {"translation": 2e-3, "orientation": math.radians(1.0), "joint": math.radians(1.0)}

#: Band of AD/FD ratios within which AD is used as a search direction (full-image score,
#: signs from a high-spp render). Measured on the tiny scene with tools/check_gradients.py
#: (0.55-1.5; docs/gradients.md); outside it, or for the masked score (whose mask is held
#: fixed, so silhouette terms are missing: ratios 0.4-12), finite differences stand in.
AD_RATIO_BAND = {"translation": (0.4, 2.0), "orientation": (0.4, 2.0), "joint": (0.4, 2.0)}


def tiny_objective(region: str = "full", ad_integrator: str = "direct_projective", edge_spp: int = 0,
                   scene=None):  # fmt: skip
    """The check's objective on the tiny scene and the pose its derivatives are taken at.

    Parameters
    ----------
    region : str
        :attr:`mitrack.score.difference.ScoreSettings.region` of the score (``full`` or
        ``masked``).
    ad_integrator : str
        AD integrator of the scene; it also renders the target (256 spp, seed 99).
    edge_spp : int
        Outline samples per pixel, as in :class:`mitrack.render.scene.RenderSettings`.
    scene : str or Path, optional
        Another scene file with the tiny scene's cameras (e.g. one lit by area lights);
        default ``scenes/tiny-test.toml``.

    Returns
    -------
    objective : Objective
        Forward renders at 32 spp.
    q : ndarray, shape (n_variables,)
        :data:`REFERENCE` moved by :data:`OFFSET`, metres and radians.
    """
    from ..body.model import default_body_path, load_body
    from ..io.toml import scenes_dir
    from ..render.renderer import Renderer
    from ..render.scene import Scene, load_scene
    from .difference import ScoreSettings
    from .objective import Objective

    spec = load_scene(scene or scenes_dir() / "tiny-test.toml")
    spec = spec.with_render(ad_integrator=ad_integrator, edge_spp=edge_spp)
    body = load_body(default_body_path())
    V = body.variables
    scene = Scene(spec, body)
    q_ref = V.pack(REFERENCE, display=True)
    scene.set_pose(q_ref)
    r = Renderer(scene)
    targets = [r.image(c, spp=256, seed=99, integrator=ad_integrator) for c in range(len(scene.cameras))]
    q = q_ref.copy()
    for name, d in OFFSET.items():
        v = V[name]
        q[V.index[name]] += d if v.kind == "translation" else math.radians(d)
    obj = Objective(scene, targets, ScoreSettings(region=region), spp=32, renderer=r)
    return obj, q


def tiny_gradient_table(region: str = "full", ad_integrator: str = "direct_projective", names=NAMES) -> list[dict]:
    """AD against finite differences for ``names`` on :func:`tiny_objective` (rows of
    :func:`gradient_table`, steps :data:`FD_STEPS`)."""
    obj, q = tiny_objective(region, ad_integrator)
    return gradient_table(obj, q, names, FD_STEPS)


def gradient_table(objective, q: np.ndarray, names, steps: dict,
                   seed: int = 5, spp: int = 32, sign_spp: int = 256, fd_spp: int = 128):  # fmt: skip
    """AD and finite-difference derivatives of the score, one row per variable.

    Parameters
    ----------
    names : list of str
        Pose variables to check.
    steps : dict
        Finite-difference step per variable kind (internal units).

    Returns
    -------
    list of dict
        ``name``, ``kind``, ``ad`` (plain), ``ad_sign`` (signs from ``sign_spp``), ``fd``,
        ``ratio`` (= ad_sign / fd) per variable; derivatives per internal unit (m, rad).
    """
    V = objective.scene.body.variables
    idx = V.indices(names)
    _, ad = objective.gradient_ad(q, idx, seed=seed, spp=spp)
    _, ad_sign = objective.gradient_ad(q, idx, seed=seed, spp=spp, sign_spp=sign_spp)
    rows = []
    for k, (name, i) in enumerate(zip(names, idx)):
        kind = V.variables[i].kind
        fd = objective.gradient_fd(q, [i], steps[kind], seed=seed, spp=fd_spp)[0]
        rows.append({"name": name, "kind": kind, "ad": float(ad[k]), "ad_sign": float(ad_sign[k]),
                     "fd": float(fd), "ratio": float(ad_sign[k] / fd) if fd else float("nan")})  # fmt: skip
    return rows
