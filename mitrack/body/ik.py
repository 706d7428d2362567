"""Inverse kinematics: the pose variables that put the body's points on 3D landmarks.

Each frame is a bounded least-squares problem (:func:`scipy.optimize.least_squares`, trust
region reflective, the variable table's bounds, internal units): the residuals are the
weighted lab-frame differences ``w_k (x_k(q) - y_k)`` (metres) between the body's points
(:func:`mitrack.body.points.body_points`) and the landmarks of that frame; a missing
landmark (NaN) drops out of its frame. The Jacobian is exact: a rotation about the lab
axis ``a`` through the pivot ``o`` moves a point ``x`` of its subtree by ``a x (x - o)``.

A point set leaves some variables undetermined (a rotation about a limb's long axis while
the next joint is straight, the clavicle's rotation about itself, the head's torsion with
only ``neck`` and ``head_top``). A small prior ``lambda * q_j`` on every joint angle
(``lambda`` = :data:`PRIOR` metres per radian, a 1 rad departure costing what 0.1 mm of
landmark error does) resolves them towards the neutral pose without pulling observable
angles by a measurable amount.

Starts: the first frame is solved from the standing pose with somersault and twist each at
0, 90, 180 and 270 deg (16 starts, the pelvis translated onto the landmarks' centroid) and
the lowest cost is kept, so that an upside-down or back-to-front fit cannot be taken;
(each start gets 20 evaluations, the best three are solved to convergence); then each
three-angle joint is tried flipped (a straight arm reached from the hanging start
may sit on the other branch of its elevation and abduction angles, the same arm direction);
among solutions whose costs lie within :data:`TIE` (2 %) of the best, the most neutral one
(smallest sum of squared joint angles) is kept. Its somersault and twist are then wrapped
into [-180, 180) deg. Every later frame starts
from the previous frame's solution and from its linear extrapolation; the lower cost wins
(on a near tie, the nearer to the previous frame). A frame with fewer than ``min_landmarks``
landmarks is flagged (``ok`` False, its pose NaN), not solved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..io.toml import InputError
from .kinematics import Kinematics, axis_rotations
from .points import POINT_NAMES, point_offsets

__all__ = ["IKResult", "solve_ik", "PRIOR", "MIN_LANDMARKS", "TIE"]

#: Weight of the neutral-pose prior on joint angles, metres of residual per radian.
PRIOR = 1e-4
#: Segments whose joint angles carry a 100 times heavier prior: the clavicles' rotations share
#: axes with the shoulders', so a shrug and an arm movement would otherwise split a rotation.
HEAVY_PRIOR_SEGMENTS = ("l_clavicle", "r_clavicle")
#: Most residual evaluations of one solve; a frame that reaches it keeps its best pose.
MAX_NFEV = 300
#: Evaluations each first-frame start gets before the best few are refined.
_SCREEN_NFEV = 20
#: Fewest landmarks a frame needs to be solved.
MIN_LANDMARKS = 6
#: Relative cost difference under which two solutions count as equally good (module docstring).
TIE = 0.02


@dataclass(frozen=True)
class IKResult:
    """Poses fitted to landmarks, frame by frame.

    Attributes
    ----------
    names : tuple of str
        Landmark (body point) names, M of them, in the landmarks' order.
    frames : ndarray of int, shape (T,)
    times : ndarray, shape (T,)
        Seconds.
    q : ndarray, shape (T, n_variables)
        Poses in internal units (metres, radians); NaN rows where ``ok`` is False.
    residual_mm : ndarray, shape (T, M)
        Distance between each body point and its landmark, millimetres; NaN where the
        landmark is missing or the frame was not solved.
    ok : ndarray of bool, shape (T,)
    reason : tuple of str
        Per frame: empty when solved, otherwise why not.
    variables : VariableTable
    """

    names: tuple
    frames: np.ndarray
    times: np.ndarray
    q: np.ndarray
    residual_mm: np.ndarray
    ok: np.ndarray
    reason: tuple
    variables: object

    def rms_mm(self) -> np.ndarray:
        """RMS residual of each solved frame over its landmarks, mm, shape (T,) (NaN if unsolved)."""
        r = self.residual_mm
        n = np.sum(np.isfinite(r), 1)
        s = np.nansum(r**2, 1)
        return np.where(n > 0, np.sqrt(s / np.maximum(n, 1)), np.nan)


class _Problem:
    """Residuals and exact Jacobian of one body's points against one frame's landmarks."""

    def __init__(self, body, names, free: np.ndarray, weights: np.ndarray):
        self.body = body
        self.kin = Kinematics(body)
        _, self.seg, self.off = point_offsets(body, names)
        var = body.variables
        self.n = len(var)
        self.free = free
        self.weights = weights
        S = len(body.segments)
        # moves[s, i]: variable i moves segment s (its own segment or an ancestor's)
        self.moves = np.zeros((S, self.n), bool)
        seg_of = [body.segment_index(v.segment) for v in var]
        for s in range(S):
            chain = {s, *body.ancestors(s)}
            self.moves[s] = [seg_of[i] in chain for i in range(self.n)]
        self.is_joint = np.array([v.kind == "joint" for v in var])
        self.prior_idx = np.flatnonzero(self.is_joint[free])
        heavy = np.array([v.segment in HEAVY_PRIOR_SEGMENTS for v in var])[free]
        self.prior_w = PRIOR * np.where(heavy[self.prior_idx], 100.0, 1.0)

    def axes_pivots(self, q):
        """Lab axis (n, 3) and pivot (n, 3) of every variable at pose ``q`` (translations: pivot 0)."""
        kin, body = self.kin, self.body
        rot = axis_rotations(kin.axes, q)
        R, p = kin.segment_transforms(q)
        axes = np.zeros((self.n, 3))
        piv = np.zeros((self.n, 3))
        for s, seg in enumerate(body.segments):
            Rs = np.eye(3) if seg.parent < 0 else R[seg.parent]
            for i in kin.orientation if seg.parent < 0 else kin.joints[s]:
                axes[i], piv[i] = Rs @ kin.axes[i], p[s]
                Rs = Rs @ rot[i]
        for i in kin.translation:
            axes[i] = kin.axes[i]
        return axes, piv

    def points(self, q):
        """Lab positions (M, 3) of the body's points, metres."""
        return self.kin.transform_points(q, self.off, self.seg)

    def setup(self, base, target, seen):
        self.base, self.target, self.seen = base, target, seen

    def full(self, x):
        q = self.base.copy()
        q[self.free] = x
        return q

    def fun(self, x):
        q = self.full(x)
        d = (self.points(q) - self.target)[self.seen] * self.weights[self.seen, None]
        return np.concatenate([d.ravel(), self.prior_w * x[self.prior_idx]])

    def jac(self, x):
        q = self.full(x)
        X = self.points(q)[self.seen]
        axes, piv = self.axes_pivots(q)
        kin = self.kin
        J = np.zeros((len(X), 3, self.n))
        rot = ~np.isin(np.arange(self.n), kin.translation)
        J[:, :, rot] = np.cross(axes[None, rot], X[:, None] - piv[None, rot]).transpose(0, 2, 1)
        J[:, :, kin.translation] = axes[kin.translation].T[None]
        J *= self.moves[self.seg[self.seen]][:, None, :]
        J *= self.weights[self.seen, None, None]
        J = J.reshape(-1, self.n)[:, self.free]
        P = np.zeros((len(self.prior_idx), len(x)))
        P[np.arange(len(self.prior_idx)), self.prior_idx] = self.prior_w
        return np.vstack([J, P])


def _weights(names, weights) -> np.ndarray:
    """Per-landmark weights (M,) from None, a dict name -> weight, or an array."""
    if weights is None:
        return np.ones(len(names))
    if isinstance(weights, dict):
        unknown = [k for k in weights if k not in names]
        if unknown:
            raise InputError(f"solve_ik(): weights for landmarks not given: {', '.join(unknown)}")
        w = np.array([float(weights.get(n, 1.0)) for n in names])
    else:
        w = np.asarray(weights, float)
        if w.shape != (len(names),):
            raise InputError(f"solve_ik(): weights has shape {w.shape}, expected ({len(names)},)")
    if np.any(~np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"solve_ik(): weights must be finite and >= 0, got {w.tolist()}")
    return w


def _first_starts(prob, var, x_base):
    """The first frame's starts: somersault and twist at 0/90/180/270 deg, pelvis on the centroid."""
    starts = []
    for s in np.radians([0.0, 90.0, 180.0, 270.0]):
        for t in np.radians([0.0, 90.0, 180.0, 270.0]):
            q = prob.base.copy()
            q[prob.free] = x_base
            for name, value in (("somersault", s), ("twist", t)):
                if name in var and var.index[name] in prob.free:
                    q[var.index[name]] = value
            tr = [i for i in prob.kin.translation if i in prob.free]
            shift = np.mean(prob.target[prob.seen] - prob.points(q)[prob.seen], 0)
            for i in tr:
                q[i] += prob.kin.axes[i] @ shift
            starts.append(q[prob.free])
    return starts


def _solve(prob, starts, lo, hi, previous=None, max_nfev=MAX_NFEV):
    """Best of ``starts``: the lowest cost, and among near ties (within :data:`TIE`) the
    nearest to ``previous`` or, without one, the most neutral (smallest sum of squared joint
    angles)."""
    results = []
    for x0 in starts:
        x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        results.append(least_squares(prob.fun, x0, jac=prob.jac, bounds=(lo, hi), method="trf",
                                     ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=max_nfev))  # fmt: skip
    best = min(r.cost for r in results)
    near = [r for r in results if r.cost <= best * (1 + TIE) + 1e-12]
    if previous is not None:
        return min(near, key=lambda r: np.linalg.norm(r.x - previous))
    return min(near, key=lambda r: np.sum(r.x[prob.prior_idx] ** 2))


def _flipped(prob, var, x, s):
    """Starts with segment ``s``'s three joint angles flipped: ``(q1 + pi, pi - q2, q3)`` and
    ``(.., q3 + pi)``, wrapped into the bounds by whole turns; those still outside are left out.

    Both give the segment's long axis the same direction as ``(q1, q2, q3)`` (the second is the
    same rotation), so a straight limb reached from the hanging start may sit on the wrong
    branch; the flipped start lets the least-squares cost (prior included) choose.
    """
    idx = prob.kin.joints[s]
    if len(idx) != 3 or not all(i in prob.free for i in idx):
        return []
    q0 = prob.full(x)
    out = []
    for turn in (0.0, np.pi):
        q = q0.copy()
        a, b, c = idx
        q[a], q[b], q[c] = q0[a] + np.pi, np.pi - q0[b], q0[c] + turn
        for i in (a, c):
            while q[i] > var.variables[i].upper:
                q[i] -= 2 * np.pi
            while q[i] < var.variables[i].lower:
                q[i] += 2 * np.pi
        if not var.out_of_bounds(q):
            out.append(q[prob.free])
    return out


def _wrap_root(q, var):
    """Somersault and twist wrapped into [-180, 180) deg where the bounds allow."""
    for name in ("somersault", "twist"):
        if name in var:
            i = var.index[name]
            w = (q[i] + np.pi) % (2 * np.pi) - np.pi
            if var.variables[i].lower <= w <= var.variables[i].upper:
                q[i] = w
    return q


def _selection(body, landmarks, frames, variables):
    """Check the landmarks' names and pick the variables and the landmark rows to solve:
    ``(names, free, rows)`` (``free``: sorted variable indices; ``rows``: positions in
    ``landmarks.frames``)."""
    names = tuple(landmarks.names)
    unknown = [n for n in names if n not in POINT_NAMES]
    if unknown:
        raise InputError(f"{landmarks.source or 'landmarks'}: not body points: {', '.join(unknown)} "
                         f"(points: {', '.join(POINT_NAMES)}; use a name map)")  # fmt: skip
    var = body.variables
    free = np.arange(len(var)) if variables is None else np.sort(var.indices(variables, "solve_ik(): variables"))
    rows = np.arange(len(landmarks.frames))
    if frames is not None:
        pos = {int(f): i for i, f in enumerate(landmarks.frames)}
        missing = [f for f in frames if int(f) not in pos]
        if missing:
            raise InputError(f"{landmarks.source or 'landmarks'}: no frame(s) {missing[:5]}")
        rows = np.array([pos[int(f)] for f in frames], int)
    return names, free, rows


def _solve_frame(prob, body, free, lo, hi, history):
    """One frame's least squares: from several starts for the first solved frame (then each
    limb flipped in turn, kept where the cost falls), else from the previous solution and
    its extrapolation. Returns the least-squares result and the solution ``x``."""
    var = body.variables
    if not history:
        screened = [_solve(prob, [x0], lo, hi, max_nfev=_SCREEN_NFEV)
                    for x0 in _first_starts(prob, var, np.zeros(len(free)))]  # fmt: skip
        starts = [r.x for r in sorted(screened, key=lambda r: r.cost)[:3]]
        prev = None
    else:
        prev = history[-1]
        starts = [prev] + ([2 * prev - history[-2]] if len(history) > 1 else [])
    r = _solve(prob, starts, lo, hi, prev)
    if not history:  # flipped limbs, one at a time, kept where the cost falls
        for s in range(1, len(body.segments)):
            flips = _flipped(prob, var, r.x, s)
            if flips:
                r = _solve(prob, [r.x, *flips], lo, hi)
    x = r.x if history else _wrap_root(prob.full(r.x), var)[free]
    return r, x


def solve_ik(body, landmarks, weights=None, frames=None, variables=None,
             min_landmarks: int = MIN_LANDMARKS) -> IKResult:  # fmt: skip
    """Fit the body's pose variables to landmarks, every frame.

    Parameters
    ----------
    body : BodyModel
    landmarks : mitrack.io.landmarks.Landmarks
        Lab frame, metres, named as the body's points (:data:`mitrack.body.points.POINT_NAMES`;
        apply a name map first). NaN marks a missing landmark.
    weights : dict or ndarray (M,), optional
        Per-landmark weight (default 1; 0 ignores a landmark).
    frames : sequence of int, optional
        Frame numbers to solve (default all), in the landmarks' order.
    variables : sequence of str, optional
        Variables to solve (default all); the others stay 0.
    min_landmarks : int
        A frame with fewer landmarks is flagged, not solved.

    Returns
    -------
    IKResult

    Raises
    ------
    InputError
        Landmark names that are not body points, bad weights, unknown frames or variables.
    """
    names, free, rows = _selection(body, landmarks, frames, variables)
    var = body.variables
    w = _weights(names, weights)
    prob = _Problem(body, names, free, w)
    prob.base = var.zeros()
    lo, hi = var.lower[free], var.upper[free]
    xyz = np.asarray(landmarks.xyz, float)

    T, M = len(rows), len(names)
    q_out = np.full((T, len(var)), np.nan)
    res = np.full((T, M), np.nan)
    ok = np.zeros(T, bool)
    reason = []
    history: list[np.ndarray] = []
    for t, row in enumerate(rows):
        y = xyz[row]
        seen = np.all(np.isfinite(y), 1) & (w > 0)
        if seen.sum() < min_landmarks:
            reason.append(f"{int(seen.sum())} of {M} landmarks (need {min_landmarks})")
            continue
        prob.setup(var.zeros(), np.where(np.isfinite(y), y, 0.0), seen)
        r, x = _solve_frame(prob, body, free, lo, hi, history)
        if r.status < 0 or not np.all(np.isfinite(r.x)):
            reason.append(f"least squares failed ({r.message})")
            continue
        q = prob.full(x)
        q_out[t], ok[t] = q, True
        d = np.linalg.norm(prob.points(q) - y, axis=1) * 1e3
        res[t] = np.where(np.all(np.isfinite(y), 1), d, np.nan)
        history.append(x)
        reason.append("")
    return IKResult(names, np.asarray(landmarks.frames)[rows], np.asarray(landmarks.times, float)[rows],
                    q_out, res, ok, tuple(reason), var)  # fmt: skip
