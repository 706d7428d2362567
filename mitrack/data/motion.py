"""Synthetic aerial movements and motion files: time histories of every pose variable.

In flight the whole-body *mass centre* follows a parabola under gravity (g = 9.81 m/s^2,
lab -Z) from its take-off position and velocity, whatever the limbs do. The orientation and
joint angles follow smooth :class:`Profile` curves through key values (minimum-jerk,
raised-cosine or linear transitions), so a limb may move fast between frames (the paper's
arms change by up to 70 deg per frame) while staying smooth. The pelvis position of each
frame is then solved exactly: translations move every segment equally, so::

    pelvis(t) = com(t) - offset(pose angles at t),   offset = mass_centre(q with pelvis at 0)

where ``mass_centre`` is :meth:`mitrack.body.kinematics.Kinematics.mass_centre`.

A :class:`~mitrack.data.profiles.FlightSpec` can ask for target *ranges* (max - min over the frames) of the pelvis
translations; the flight time (vertical) and the take-off velocity (A-P, lateral) are then
solved so that the pelvis, not only the mass centre, has those ranges.

Presets (:data:`PRESETS`, in :mod:`mitrack.data.presets`; see ``docs/formats.md``):
``half-twist`` (the paper's synthetic sequence), ``star-jump``, ``piked`` and ``twisting``
(stand-ins for its three video movements). Motions are written and read as CSV (``frame``, ``time_s``, one column per
variable named ``NAME_m`` or ``NAME_deg``; metres and degrees).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..body.kinematics import G
from ..body.pose import VariableTable
from ..io.toml import InputError
from .presets import PRESETS, preset
from .profiles import SHAPES, TRANSLATIONS, FlightSpec, Profile, ramp  # noqa: F401  (also importable from here)


@dataclass
class Motion:
    """Time histories of all pose variables of a body.

    Attributes
    ----------
    name : str
    variables : VariableTable
        The body's variables; columns of ``q`` follow its order.
    frames : ndarray of int, shape (F,)
        Frame numbers, strictly increasing.
    times : ndarray, shape (F,)
        Seconds, strictly increasing.
    q : ndarray, shape (F, n_variables)
        Poses in internal units (metres, radians).
    com : ndarray, shape (F, 3), or None
        Mass-centre path (lab frame, metres) when the motion was generated.
    """

    name: str
    variables: VariableTable
    frames: np.ndarray
    times: np.ndarray
    q: np.ndarray
    com: np.ndarray | None = None

    @property
    def names(self) -> list[str]:
        return self.variables.names

    @property
    def fps(self) -> float:
        """Frames per second from the median time step (0 for a single frame)."""
        if len(self.times) < 2:
            return 0.0
        return float(1.0 / np.median(np.diff(self.times) / np.diff(self.frames)))

    def display(self) -> np.ndarray:
        """Poses in metres and degrees, shape (F, n_variables)."""
        return self.variables.to_display(self.q)

    def ranges(self) -> dict:
        """``max - min`` over the frames of each variable, metres and degrees."""
        return dict(zip(self.names, np.ptp(self.display(), axis=0).tolist(), strict=True))

    def moving(self, tol: float = 1e-9) -> list[str]:
        """Names of the variables that change over the frames (body-table order)."""
        return [n for n, r in self.ranges().items() if r > tol]

    def select(self, index) -> "Motion":
        """A copy with rows ``index`` (slice or integer array) only."""
        com = None if self.com is None else self.com[index]
        return replace(self, frames=self.frames[index], times=self.times[index],
                       q=self.q[index], com=com)  # fmt: skip

    def header(self) -> list[str]:
        return ["frame", "time_s"] + [f"{v.name}_{v.display_unit}" for v in self.variables]

    def csv_text(self) -> str:
        """The motion CSV: ``frame,time_s,NAME_m|NAME_deg,...``, 9 significant digits."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.header())
        for f, t, row in zip(self.frames, self.times, self.display(), strict=True):
            w.writerow([int(f), f"{float(t):.9g}"] + [f"{float(v):.9g}" for v in row])
        return buf.getvalue()

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write :meth:`csv_text` to ``path`` atomically."""
        from ..io.files import atomic_write_text

        atomic_write_text(path, self.csv_text())


# ---------------------------------------------------------------------------- generation
def _solve_range(basis: np.ndarray, offset: np.ndarray, target: float, what: str) -> float:
    """The larger ``lam`` with ``ptp(lam * basis - offset) == target`` (ptp is convex)."""
    from scipy.optimize import brentq, minimize_scalar

    def f(lam):
        return float(np.ptp(lam * basis - offset)) - target

    scale = max(float(np.ptp(basis)), 1e-12)
    lo = minimize_scalar(f, bracket=(-1.0 / scale, 1.0 / scale)).x
    if f(lo) > 0:
        raise InputError(
            f"motion.generate(): {what}: range {target:.4g} m is below the smallest the "
            f"posture allows ({f(lo) + target:.4g} m)"
        )
    hi = lo + 1.0 / scale
    while f(hi) < 0:
        hi = lo + 2 * (hi - lo)
    return float(brentq(f, lo, hi, xtol=1e-12))


def generate(spec: FlightSpec, body) -> Motion:
    """Time histories of all pose variables of ``body`` for a flight.

    Parameters
    ----------
    spec : FlightSpec
    body : BodyModel
        Needs segment masses (for the mass centre).

    Returns
    -------
    Motion
        ``spec.n_frames`` frames numbered from 0, mass centre on an exact parabola.
    """
    from ..body.kinematics import Kinematics

    var = body.variables
    if spec.n_frames < 2:
        raise InputError(f"motion.generate(): {spec.name}: needs >= 2 frames, got {spec.n_frames}")
    for name in spec.profiles:
        if name not in var or var[name].kind == "translation":
            raise InputError(f"motion.generate(): {spec.name}: profile {name!r} is not an "
                             f"angle of body {body.name!r}")  # fmt: skip
    u = np.linspace(0.0, 1.0, spec.n_frames)
    q = np.zeros((spec.n_frames, len(var)))
    for name, prof in spec.profiles.items():
        q[:, var.index[name]] = np.radians(prof(u))
    kin = Kinematics(body)
    offset = np.array([kin.mass_centre(row) for row in q])  # pelvis at the lab origin
    pelvis = {n: var.index[n] for n in TRANSLATIONS}

    # --- vertical: flight time of a symmetric flight from the vertical range
    fps = float(spec.fps)
    if "pelvis_vertical" in spec.pelvis_ranges:
        target = float(spec.pelvis_ranges["pelvis_vertical"])
        t2 = _solve_range(G * (u - u**2) / 2, offset[:, 2], target, "pelvis_vertical")
        fps = (spec.n_frames - 1) / math.sqrt(t2)
    t = np.arange(spec.n_frames) / fps
    vel = [spec.velocity[0], spec.velocity[1], spec.velocity[2]]
    if vel[2] is None:
        vel[2] = G * t[-1] / 2
    for axis, name in ((0, "pelvis_ap"), (1, "pelvis_lateral")):
        if name in spec.pelvis_ranges:
            vel[axis] = _solve_range(t, offset[:, axis], float(spec.pelvis_ranges[name]), name)

    # --- mass centre on the parabola, pelvis from the pose-dependent offset
    start = np.array(spec.com_start, float)
    com = start + np.outer(t, vel) + np.outer(-0.5 * G * t**2, [0, 0, 1.0])
    pel = com - offset
    if spec.centre_xy is not None:
        for axis in (0, 1):
            shift = spec.centre_xy[axis] - 0.5 * (pel[:, axis].max() + pel[:, axis].min())
            pel[:, axis] += shift
            com[:, axis] += shift
    for axis, name in enumerate(TRANSLATIONS):
        q[:, pelvis[name]] = pel[:, axis]
    return Motion(spec.name, var, np.arange(spec.n_frames), t, q, com)


# ---------------------------------------------------------------------------- files
def _column_variable(col: str, var: VariableTable) -> str | None:
    """Variable named by a CSV column: ``NAME``, ``NAME_m`` or ``NAME_deg`` (unit checked)."""
    if col in var:
        return col
    for unit in ("m", "deg"):
        base = col[: -len(unit) - 1]
        if col.endswith("_" + unit) and base in var and var[base].display_unit == unit:
            return base
    return None


def read_motion_csv(path: str | os.PathLike, body, name: str | None = None) -> Motion:
    """Read a motion CSV (see ``docs/formats.md``, *Motion files*).

    Parameters
    ----------
    path : str or Path
        Columns ``frame`` (integers, increasing), ``time_s`` (seconds, strictly increasing)
        and any of the body's variables as ``NAME_m`` / ``NAME_deg`` (or bare ``NAME``) in
        metres and degrees; variables without a column are 0.
    body : BodyModel

    Raises
    ------
    InputError
        Naming the file and the column or row: unknown variable, duplicate column, a value
        that is not a finite number, non-increasing frame or time.
    """
    from ..io.files import read_csv_rows
    from ..io.validate import parse_integer, parse_number

    path = Path(path)
    header, rows = read_csv_rows(path)
    var = body.variables
    for key in ("frame", "time_s"):
        if key not in header:
            raise InputError(f"{path}: missing column {key!r} (header: {', '.join(header)})")
    cols: dict[str, int] = {}
    for col in header:
        if col in ("frame", "time_s"):
            continue
        vname = _column_variable(col, var)
        if vname is None:
            raise InputError(f"{path}: column {col!r}: unknown pose variable of body "
                             f"{body.name!r} (or wrong unit suffix)")  # fmt: skip
        if vname in cols:
            raise InputError(f"{path}: column {col!r}: variable {vname!r} given twice")
        cols[vname] = var.index[vname]
    if not rows:
        raise InputError(f"{path}: no rows")
    frames, times = [], []
    disp = np.zeros((len(rows), len(var)))
    for i, (line, row) in enumerate(rows):
        where = f"{path}: row {line}"
        frames.append(parse_integer(row["frame"], f"{where}: frame"))
        times.append(parse_number(row["time_s"], f"{where}: time_s"))
        for col in header:
            if col not in ("frame", "time_s"):
                disp[i, cols[_column_variable(col, var)]] = parse_number(row[col], f"{where}: {col}")
        if i and frames[i] <= frames[i - 1]:
            raise InputError(f"{where}: frame {frames[i]} does not follow frame {frames[i - 1]}")
        if i and times[i] <= times[i - 1]:
            raise InputError(f"{where}: time_s {times[i]!r} is not after the previous row's "
                             f"{times[i - 1]!r} (time must increase)")  # fmt: skip
    return Motion(name or path.stem, var, np.array(frames), np.array(times), var.from_display(disp))


def load_motion(source: str, body) -> Motion:
    """A preset by name, or a motion CSV file by path (``--motion`` of ``mitrack synth``)."""
    if source in PRESETS:
        return generate(preset(source), body)
    p = Path(source)
    if p.suffix.lower() == ".csv" or p.exists():
        if not p.is_file():
            raise InputError(f"--motion: {p}: file does not exist")
        return read_motion_csv(p, body)
    return generate(preset(source), body)  # raises: unknown preset


def resample(motion, rate_hz: float, body, spec=None):
    """The motion at another field rate, over the same span of time.

    Angles come from the preset's profiles when ``spec`` is given (exact), else from a cubic
    spline through the frames. A motion with a mass-centre path (a generated flight) keeps
    it on its parabola (a quadratic fit, exact for a parabola) and its pelvis is solved from
    it as :func:`mitrack.data.motion.generate` does; otherwise the translations are splined
    too. At times the two rates share, the poses are the original ones.

    Parameters
    ----------
    motion : Motion
    rate_hz : float
        Fields per second (0, or the motion's own rate: the motion unchanged).
    body : BodyModel
        The motion's body (for the mass centre).
    spec : FlightSpec, optional

    Returns
    -------
    Motion
        Frames numbered from the first frame of ``motion``, ``floor(span * rate) + 1`` of them.
    """
    from scipy.interpolate import CubicSpline

    from ..body.kinematics import Kinematics
    from .profiles import TRANSLATIONS

    if rate_hz <= 0 or len(motion.times) < 2 or abs(rate_hz - motion.fps) <= 1e-9 * rate_hz:
        return motion
    t0, span = float(motion.times[0]), float(motion.times[-1] - motion.times[0])
    n = int(math.floor(span * rate_hz + 1e-6)) + 1
    t = t0 + np.arange(n) / rate_hz
    var = motion.variables
    trans = [var.index[v.name] for v in var if v.kind == "translation"]
    if spec is not None:
        q = np.zeros((n, len(var)))
        u = (t - t0) / span
        for name, prof in spec.profiles.items():
            q[:, var.index[name]] = np.radians(prof(u))
    else:
        q = CubicSpline(motion.times, motion.q, axis=0)(t)
    com = None
    if motion.com is not None:
        coef = [np.polyfit(motion.times - t0, motion.com[:, a], 2) for a in range(3)]
        com = np.stack([np.polyval(c, t - t0) for c in coef], axis=1)
        q[:, trans] = 0.0  # the pelvis at the lab origin: the mass centre is the offset
        kin = Kinematics(body)
        pelvis = com - np.array([kin.mass_centre(row) for row in q])
        for axis, name in enumerate(TRANSLATIONS):
            q[:, var.index[name]] = pelvis[:, axis]
    return replace(motion, name=f"{motion.name}-{rate_hz:g}hz", frames=motion.frames[0] + np.arange(n),
                   times=t, q=q, com=com)  # fmt: skip
