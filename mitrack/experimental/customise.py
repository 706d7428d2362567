"""Body customisation (experimental): fit the ellipsoids' sizes to the images.

The tracking body is derived from anthropometric measurements (:mod:`mitrack.body.derive`),
but 33 ellipsoids cannot take a person's exact shape, and where they differ the score's
minimum moves: a bias common to every field, which no fit across fields removes. This
module fits the ellipsoids to the images themselves, jointly with the poses of
tracked fields, on the tracker's own colour score:

* **Shape variables** (:class:`ShapeModel`): per ellipsoid the logarithms of its three
  semi-axes relative to the measured ones and an offset of its centre along its longest
  axis (metres). The skeleton (joint centres, segment masses) and the ellipsoids'
  orientations stay as measured. ``free`` chooses which of them move.
* **Objective** (:func:`fit_shape`): the mean over fields of each field's window colour
  score at its own pose (the tracker's final-scale views, windows fixed), plus a Gaussian
  prior that keeps the shape near the measured body.
* **Gradients**: one differentiable render per camera and field gives the score's
  derivative w.r.t. every posed vertex (:meth:`Objective.gradient_vertices`); the chain
  rule to the shape variables is exact (:meth:`ShapeModel.chain`), to the pose variables by
  central differences of the (smooth, cheap) posing (:func:`pose_chain`). The descent is
  the tracker's (:func:`mitrack.optimise.descent.gradient_descent`: BFGS directions in variables
  scaled by their prior or increment, a line search on the forward score at a fixed seed
  that never accepts a worse value).
* :func:`write_body` writes the measured body file with the fitted ellipsoids.

Status (figures in docs/model.md, *Body customisation*): the fit lowers the score but has
not removed the tracked body's height bias: fitted jointly, the poses slide along the flat
pike valley while the shape changes, and a body fitted at the true poses can grow
ellipsoids far beyond a person's proportions. It is a tested foundation for the roadmap's
body customisation, not a tracking option; :mod:`mitrack.experimental.fit_body_shape` is its
command line. Nothing outside :mod:`mitrack.experimental` imports it.
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import optimise as opt
from ..body.mesh import BodyMesh
from ..body.model import BodyModel
from ..io.files import atomic_write_text


class ShapeModel:
    """Ellipsoid sizes as variables: ``theta`` of shape (n_ellipsoids, 4).

    ``theta[e, :3]`` are the natural logarithms of the ratio of semi-axes to the measured
    ones (0: as measured), ``theta[e, 3]`` the centre's offset along the ellipsoid's longest
    axis (metres, in the segment frame).

    Parameters
    ----------
    body : BodyModel
        The measured body (with ellipsoids).
    mesh : BodyMesh
        Its ellipsoid mesh (:func:`mitrack.body.mesh.ellipsoid_mesh`).
    """

    N_PER_ELLIPSOID = 4

    def __init__(self, body: BodyModel, mesh: BodyMesh):
        if not body.ellipsoids or len(mesh.part_names) != len(body.ellipsoids):
            raise ValueError(f"ShapeModel(): body {body.name!r} needs an ellipsoid mesh (one part per ellipsoid)")
        self.body, self.mesh = body, mesh
        E = body.ellipsoids
        self.centre = np.array([e.centre for e in E], float)  # (E, 3) segment frame
        self.semi = np.array([e.semi_axes for e in E], float)  # (E, 3)
        self.rot = np.array([e.rotation for e in E], float)  # (E, 3, 3) columns: own axes
        self.long = np.argmax(self.semi, axis=1)  # (E,) index of the longest axis
        self.long_axis = self.rot[np.arange(len(E)), :, self.long]  # (E, 3)
        p = mesh.part
        # unit-sphere coordinates of every vertex: v = c + R (s * u)
        self.u = np.einsum("nji,nj->ni", self.rot[p], mesh.vertices - self.centre[p]) / self.semi[p]

    def zeros(self) -> np.ndarray:
        return np.zeros((len(self.semi), self.N_PER_ELLIPSOID))

    def ellipsoids(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Semi-axes (E, 3) and centres (E, 3, segment frame) for ``theta``."""
        theta = np.asarray(theta, float).reshape(-1, self.N_PER_ELLIPSOID)
        return self.semi * np.exp(theta[:, :3]), self.centre + theta[:, 3:4] * self.long_axis

    def mesh_for(self, theta: np.ndarray) -> BodyMesh:
        """The mesh with the ellipsoids of ``theta`` (same topology: no recompilation)."""
        s, c = self.ellipsoids(theta)
        p = self.mesh.part
        verts = c[p] + np.einsum("nij,nj->ni", self.rot[p], s[p] * self.u)
        n = np.einsum("nij,nj->ni", self.rot[p], self.u / s[p])
        return replace(self.mesh, vertices=verts, normals=n / np.linalg.norm(n, axis=1, keepdims=True))

    def chain(self, theta: np.ndarray, grad_world: np.ndarray, seg_rot: np.ndarray) -> np.ndarray:
        """Derivative w.r.t. ``theta`` from the derivative w.r.t. the posed vertices.

        Parameters
        ----------
        grad_world : ndarray, shape (N, 3)
            d score / d vertex position, lab frame.
        seg_rot : ndarray, shape (n_segments, 3, 3)
            Segment rotations of the pose (:meth:`Kinematics.segment_transforms`).

        Returns
        -------
        ndarray, shape (n_ellipsoids, 4)
        """
        s, _ = self.ellipsoids(theta)
        p = self.mesh.part
        g_local = np.einsum("nji,nj->ni", seg_rot[self.mesh.segment], grad_world)  # R_seg^T g
        g_own = np.einsum("nji,nj->ni", self.rot[p], g_local)  # in the ellipsoid's axes
        out = np.zeros((len(self.semi), self.N_PER_ELLIPSOID))
        np.add.at(out[:, :3], p, g_own * s[p] * self.u)  # d v / d log s_k = R e_k s_k u_k
        np.add.at(out[:, 3], p, np.einsum("ni,ni->n", g_local, self.long_axis[p]))
        return out


@dataclass
class ShapeFit:
    """Result of :func:`fit_shape`.

    Attributes
    ----------
    theta : ndarray, shape (n_ellipsoids, 4)
    poses : ndarray, shape (n_fields, n_variables)
        The fields' poses after the joint fit (internal units).
    score_start, score_end : float
        Mean colour score over the fields before and after (without the prior).
    history : list of dict
        Per iteration: ``objective``, ``score``, ``step``, ``evaluations``.
    seconds : float
    """

    theta: np.ndarray
    poses: np.ndarray
    score_start: float
    score_end: float
    history: list = field(default_factory=list)
    seconds: float = 0.0


def pose_chain(scene, q: np.ndarray, idx, grad_world: np.ndarray, steps) -> np.ndarray:
    """d score / d q[idx] from d score / d posed vertices (vertex motion by central differences).

    Parameters
    ----------
    scene : Scene
    q : ndarray, shape (n_variables,)
    idx : sequence of int
        Pose variables.
    grad_world : ndarray, shape (N, 3)
        From :meth:`mitrack.score.objective.Objective.gradient_vertices` at ``q``.
    steps : sequence of float
        Difference step per variable (internal units); the posing is smooth, so 1e-4 m and
        1e-3 rad are far inside its linear range.
    """
    out = np.zeros(len(idx))
    for j, (i, h) in enumerate(zip(idx, steps)):
        qp, qm = np.array(q, float), np.array(q, float)
        qp[i] += h
        qm[i] -= h
        out[j] = float(np.sum(grad_world * (scene.world_vertices(qp) - scene.world_vertices(qm)))) / (2 * h)
    return out


class _Joint:
    """Mean score over fields as a function of the shape and of the tracked pose variables."""

    def __init__(self, tracker, frames, poses, spp, ad_spp, seed):
        cfg = tracker.config
        self.frames, self.seed, self.ad_spp = list(frames), int(seed), int(ad_spp)
        self.scene = tracker.scene(cfg.render.scale)
        self.shape = ShapeModel(tracker.body, self.scene.measured_mesh)
        self.poses0 = np.array(poses, float)
        self.idx = np.asarray(tracker.tracked)
        V = tracker.V
        self.steps = np.array([1e-3 if V.variables[i].is_angle else 1e-4 for i in self.idx])
        views = [tracker.view(f, cfg.render.scale, q) for f, q in zip(self.frames, self.poses0)]
        self.objs = [v.objective(cfg.score_settings, spp, None, cfg.render.integrator) for v in views]
        self.evaluations = 0

    def set_shape(self, theta) -> None:
        self.scene.set_mesh(self.shape.mesh_for(theta))
        for o in self.objs:
            o.forget()  # a remembered score belongs to the old shape

    def value(self, theta, Q) -> float:
        self.set_shape(theta)
        self.evaluations += 1
        return float(np.mean([o.value(q, seed=self.seed) for o, q in zip(self.objs, Q)]))

    def gradient(self, theta, Q) -> tuple[np.ndarray, np.ndarray]:
        """d mean score / d theta (E, 4) and d mean score / d Q[:, idx] (F, n_idx)."""
        self.set_shape(theta)
        g_theta = np.zeros_like(theta)
        g_q = np.zeros((len(Q), len(self.idx)))
        for k, (obj, q) in enumerate(zip(self.objs, Q)):
            _, gw = obj.gradient_vertices(q, seed=self.seed, spp=self.ad_spp)
            gw /= len(Q)
            g_theta += self.shape.chain(theta, gw, self.scene.kin.segment_transforms(q)[0])
            g_q[k] = pose_chain(self.scene, q, self.idx, gw, self.steps)
            self.evaluations += 1
        return g_theta, g_q


#: Shape variables that :func:`fit_shape` can free (see its ``free``).
FREE_KINDS = ("widths", "lengths", "offsets")


class _Coordinates:
    """The joint fit's coordinates ``x``: shape and poses in prior deviations and tracker increments.

    ``x`` holds the shape ``theta / sig_theta`` (E * 4: three log semi-axes and a centre
    offset per ellipsoid), each field's tracked variables ``(Q - poses0)[:, idx] / sig_q``
    (n_fields * n_idx) and, for airborne fields (``times`` given), the translations' common
    offset ``c`` and velocity ``v`` (2 * n_translations, in increments and increments per s).
    ``keep`` (bool, like ``x``) marks the coordinates that move. See :func:`fit_shape`.
    """

    def __init__(self, tracker, J: _Joint, free, fit_poses: bool, times, prior_scale: float, prior_offset_m: float):
        start = tracker.config.start
        E = len(J.shape.semi)
        sig_theta = np.tile([prior_scale] * 3 + [prior_offset_m], (E, 1))
        V = tracker.V
        sig_q = np.array([math.radians(start.step_deg) if V.variables[i].is_angle else start.step_m for i in J.idx])
        nF = len(J.frames)
        mask = np.zeros((E, 4), bool)
        short = np.ones((E, 3), bool)
        short[np.arange(E), J.shape.long] = False
        if "widths" in free:
            mask[:, :3] |= short
        if "lengths" in free:
            mask[:, :3] |= ~short
        if "offsets" in free:
            mask[:, 3] = True
        trans = np.array([V.variables[i].kind == "translation" for i in J.idx])
        tied = times is not None and fit_poses
        dt = np.asarray(times, float) - np.mean(times) if tied else np.zeros(nF)
        if tied and len(dt) != nF:
            raise ValueError(f"fit_shape(): {len(dt)} times for {nF} fields")
        pose_mask = np.tile(~trans if tied else np.ones(len(J.idx), bool), nF) & bool(fit_poses)
        self.J, self.E, self.nF, self.trans, self.dt = J, E, nF, trans, dt
        self.sig_theta, self.sig_q, self.n_theta, self.nP = sig_theta, sig_q, sig_theta.size, nF * len(J.idx)
        self.keep = np.concatenate([mask.ravel(), pose_mask, np.full(2 * int(trans.sum()), tied)])

    def unpack(self, x):
        """``(theta (E, 4), Q (n_fields, n_variables))`` of coordinates ``x``."""
        J, n_theta, nP, trans = self.J, self.n_theta, self.nP, self.trans
        theta = x[:n_theta].reshape(self.E, 4) * self.sig_theta
        Q = J.poses0.copy()
        Q[:, J.idx] += x[n_theta : n_theta + nP].reshape(self.nF, -1) * self.sig_q
        c, v = np.split(x[n_theta + nP :], 2)
        cols = J.idx[trans]
        Q[:, cols] += (c[None] + v[None] * self.dt[:, None]) * self.sig_q[trans]
        return theta, Q

    def chain(self, gt, gq):
        """The gradient in ``x`` of one in ``theta`` (E, 4) and in ``Q[:, idx]`` (n_fields, n_idx)."""
        sig_q, trans = self.sig_q, self.trans
        gt_ = gq[:, trans] * sig_q[trans]
        return np.concatenate([(gt * self.sig_theta).ravel(), (gq * sig_q).ravel(), gt_.sum(0),
                               (gt_ * self.dt[:, None]).sum(0)])  # fmt: skip


def _descend(objective, gradient, keep, bound: float, seed: int, iterations: int, free, fit_poses):
    """Gradient descent over the coordinates that ``keep`` frees, from 0 within ``+-bound``.

    ``objective(x)`` gives ``(penalised score, score)``. Returns the descent's result and the
    (unpenalised) scores at the start and at the end.
    """
    n = keep.size
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        raise ValueError(f"fit_shape(): nothing to fit (free={free!r}, fit_poses={fit_poses})")
    last = {}

    def f(x, seed=0):
        s, score = objective(x)
        last[x.tobytes()] = score
        return s

    def grad(x, sub, seed=0):
        return float("nan"), gradient(x)[sub]

    x0 = np.zeros(n)
    res = opt.gradient_descent(f, grad, x0, idx, np.ones(idx.size), np.full(n, -bound), np.full(n, bound),
                               seed, iterations=iterations)  # fmt: skip

    def score_at(x):  # gradient_descent has evaluated the start and its answer already
        return last[x.tobytes()] if x.tobytes() in last else objective(x)[1]

    score_start, score_end = score_at(x0), score_at(res.q)
    return res, score_start, score_end


def fit_shape(tracker, frames, poses, iterations: int = 30, prior_scale: float = 0.1,
              prior_offset_m: float = 0.01, prior_weight: float = 1e-3, spp: int | None = None,
              ad_spp: int | None = None, seed: int = 0, free=("widths", "lengths", "offsets"),
              fit_poses: bool = True, times=None, bound: float = 4.0, log=print) -> ShapeFit:  # fmt: skip
    """Fit the ellipsoids (and the fields' poses) to the images of tracked fields.

    Parameters
    ----------
    tracker : mitrack.track.tracker.Tracker
        Supplies the body, the scene at the final scale, the views and the score settings.
    frames : sequence of int
        Fields to fit.
    poses : ndarray, shape (n_fields, n_variables)
        Their tracked poses (internal units): the start of the joint fit.
    iterations : int
        Most gradient evaluations (each renders every field differentiably).
    prior_scale, prior_offset_m : float
        Standard deviations of the prior on the log semi-axes and on the centre offsets (m).
    prior_weight : float
        Score units per unit of the prior's squared Mahalanobis norm (``0.5 w |theta/sigma|^2``).
    spp, ad_spp : int, optional
        Samples per pixel of forward and differentiable renders (default: the tracker's).
    seed : int
        Render seed, fixed throughout (common random numbers).
    free : sequence of {"widths", "lengths", "offsets"}
        Shape variables that move: the two shorter semi-axes, the longest, the centre offset.
    fit_poses : bool
        Fit the fields' tracked variables too (False: poses held, e.g. at known truth).
    times : ndarray, shape (n_fields,), optional
        The fields' times (s), for airborne fields: their tracked translations then move
        together, by ``c + v (t - mean t)`` (6 variables), so that the mass centres stay on
        a parabola (start from flight-fitted poses, ``track-flight.csv``) and no field can
        slide alone along a flat valley of the score.
    bound : float
        Every variable stays within ``bound`` prior standard deviations (shape) or tracker
        increments (``step_m``, ``step_deg``; poses) of its start.

    Returns
    -------
    ShapeFit
    """
    unknown = set(free) - set(FREE_KINDS)
    if unknown:
        raise ValueError(f"fit_shape(): free: unknown shape variables {sorted(unknown)}; choose from {FREE_KINDS}")
    cfg = tracker.config
    t0 = time.perf_counter()
    J = _Joint(tracker, frames, poses, spp or cfg.render.spp, ad_spp or cfg.render.ad_spp, seed)
    X = _Coordinates(tracker, J, free, fit_poses, times, prior_scale, prior_offset_m)
    n_theta = X.n_theta

    def objective(x):
        theta, Q = X.unpack(x)
        s = J.value(theta, Q)
        return s + 0.5 * prior_weight * float(np.sum(x[:n_theta] ** 2)), s

    def gradient(x):
        theta, Q = X.unpack(x)
        gt, gq = J.gradient(theta, Q)
        g = X.chain(gt, gq)
        g[:n_theta] += prior_weight * x[:n_theta]
        return np.where(X.keep, g, 0.0)

    res, score_start, score_end = _descend(objective, gradient, X.keep, bound, seed, iterations, free, fit_poses)
    theta, Q = X.unpack(res.q)
    J.set_shape(theta)  # the scene is left with the fitted shape
    log(f"customise: {len(J.frames)} fields, score {score_start:.6f} -> {score_end:.6f} "
        f"({res.gradient_evaluations} gradients, {res.evaluations} evaluations)")  # fmt: skip
    return ShapeFit(theta, Q, score_start, score_end, res.history, time.perf_counter() - t0)


def write_body(body_path: str | Path, shape: ShapeModel, theta: np.ndarray, out: str | Path,
               note: str = "") -> Path:  # fmt: skip
    """Write the body file ``body_path`` with the ellipsoids of ``theta`` to ``out``."""
    import tomli_w

    body_path, out = Path(body_path), Path(out)
    with open(body_path, "rb") as f:
        doc = tomllib.load(f)
    s, c = shape.ellipsoids(theta)
    names = [e.name for e in shape.body.ellipsoids]
    rows = doc.get("ellipsoid", [])
    if len(rows) != len(names):
        raise ValueError(f"write_body(): {body_path} has {len(rows)} ellipsoids, the fit {len(names)}")
    for k, row in enumerate(rows):
        row["centre"] = [round(float(x), 6) for x in c[k]]
        row["semi_axes"] = [round(float(x), 6) for x in s[k]]
    doc["body"]["name"] = doc["body"].get("name", body_path.stem) + "-customised"
    doc["body"]["description"] = (doc["body"].get("description", "") + " " + note).strip()
    header = (
        f"# Written by mitrack.experimental.customise.write_body from {body_path.as_posix()}: "
        "ellipsoids fitted to\n# images (python -m mitrack.experimental.fit_body_shape). "
        "Format: docs/model.md.\n"
    )
    atomic_write_text(out, header + tomli_w.dumps(doc))
    return out
