"""Synthetic aerial movements and motion files: time histories of every pose variable.

In flight the whole-body *mass centre* follows a parabola under gravity (g = 9.81 m/s^2,
lab -Z) from its take-off position and velocity, whatever the limbs do. The orientation and
joint angles follow smooth :class:`Profile` curves through key values (minimum-jerk,
raised-cosine or linear transitions), so a limb may move fast between frames (the paper's
arms change by up to 70 deg per frame) while staying smooth. The pelvis position of each
frame is then solved exactly: translations move every segment equally, so::

    pelvis(t) = com(t) - offset(pose angles at t),   offset = mass_centre(q with pelvis at 0)

where ``mass_centre`` is :meth:`mitrack.body.kinematics.Kinematics.mass_centre`.

A :class:`FlightSpec` can ask for target *ranges* (max - min over the frames) of the pelvis
translations; the flight time (vertical) and the take-off velocity (A-P, lateral) are then
solved so that the pelvis, not only the mass centre, has those ranges.

Presets (:data:`PRESETS`; see ``docs/formats.md``): ``half-twist`` (the paper's synthetic
sequence), ``star-jump``, ``piked`` and ``twisting`` (stand-ins for its three video
movements). Motions are written and read as CSV (``frame``, ``time_s``, one column per
variable named ``NAME_m`` or ``NAME_deg``; metres and degrees).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from ..io.toml import InputError
from ..body.kinematics import G
from ..body.pose import VariableTable

SHAPES = ("minjerk", "cosine", "linear")
TRANSLATIONS = ("pelvis_ap", "pelvis_lateral", "pelvis_vertical")


def _blend(s: np.ndarray, shape: str) -> np.ndarray:
    """Transition from 0 to 1 over ``s`` in [0, 1] (zero end velocity unless linear)."""
    if shape == "minjerk":
        return s**3 * (10 - 15 * s + 6 * s**2)
    if shape == "cosine":
        return 0.5 - 0.5 * np.cos(np.pi * s)
    return s


@dataclass(frozen=True)
class Profile:
    """Time history of one variable through key values.

    Attributes
    ----------
    keys : tuple of (phase, value)
        ``phase`` is the fraction of the motion's duration in [0, 1], strictly increasing;
        ``value`` is in display units (metres or degrees). Before the first key and after
        the last the value is held.
    shape : str
        Transition between consecutive keys: ``minjerk`` (quintic, zero velocity and
        acceleration at the keys), ``cosine`` (raised cosine) or ``linear``.
    """

    keys: tuple
    shape: str = "minjerk"

    def __post_init__(self):
        keys = tuple((float(u), float(v)) for u, v in self.keys)
        if not keys:
            raise ValueError("Profile(): needs at least one key")
        u = np.array([k[0] for k in keys])
        if np.any(u < 0) or np.any(u > 1) or np.any(np.diff(u) <= 0):
            raise ValueError(f"Profile(): phases must increase within [0, 1], got {u.tolist()}")
        if self.shape not in SHAPES:
            raise ValueError(f"Profile(): shape must be one of {SHAPES}, got {self.shape!r}")
        object.__setattr__(self, "keys", keys)

    def __call__(self, phase) -> np.ndarray:
        """Values (display units) at ``phase`` (array, fractions of the duration)."""
        u = np.atleast_1d(np.asarray(phase, float))
        ku = np.array([k[0] for k in self.keys])
        kv = np.array([k[1] for k in self.keys])
        out = np.full(u.shape, kv[0])
        for i in range(len(ku) - 1):
            s = np.clip((u - ku[i]) / (ku[i + 1] - ku[i]), 0.0, 1.0)
            out = np.where(u >= ku[i], kv[i] + (kv[i + 1] - kv[i]) * _blend(s, self.shape), out)
        return out


def ramp(u0: float, u1: float, v0: float, v1: float, shape: str = "minjerk") -> Profile:
    """A single transition from ``v0`` at phase ``u0`` to ``v1`` at phase ``u1``."""
    return Profile(((u0, v0), (u1, v1)), shape)


@dataclass(frozen=True)
class FlightSpec:
    """A configurable aerial movement.

    Attributes
    ----------
    name : str
    n_frames : int
        Frames from take-off (frame 0) to the last, evenly spaced in time.
    fps : float
        Frames per second (replaced when ``pelvis_ranges`` sets the vertical range).
    profiles : mapping of str to Profile
        Orientation and joint angles (degrees) by variable name; others stay 0.
    com_start : tuple of float, shape (3,)
        Mass-centre position at frame 0, lab frame, metres.
    velocity : tuple of float or None, shape (3,)
        Mass-centre velocity at frame 0 (m/s). A ``None`` vertical entry means a symmetric
        flight (the mass centre lands at its take-off height at the last frame).
    pelvis_ranges : mapping of str to float
        Target ``max - min`` over the frames (metres) of ``pelvis_ap`` (solves the A-P
        velocity), ``pelvis_lateral`` (the lateral velocity) and ``pelvis_vertical`` (the
        flight time of a symmetric flight, hence ``fps``).
    centre_xy : tuple of float or None
        When given, ``com_start`` x and y are shifted so that the pelvis path's A-P and
        lateral mid-range lie here (metres), e.g. the middle of the cameras' views.
    description : str
    """

    name: str
    n_frames: int
    fps: float
    profiles: Mapping[str, Profile]
    com_start: tuple = (0.0, 0.0, 1.2)
    velocity: tuple = (0.0, 0.0, None)
    pelvis_ranges: Mapping[str, float] = field(default_factory=dict)
    centre_xy: tuple | None = (0.5, 0.0)
    description: str = ""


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


# ---------------------------------------------------------------------------- presets
def _pair(name: str, profile: Profile) -> dict:
    return {f"l_{name}": profile, f"r_{name}": profile}


def half_twist() -> FlightSpec:
    """The paper's synthetic half-twisting forward somersault (11 frames, 10 variables).

    Ranges (pelvis): vertical 790 mm, A-P 980 mm, lateral 10 mm; somersault 282 deg,
    tilt 6 deg, twist 175 deg; both arm abductions 130 deg (overhead 170 -> 40 deg, up to
    ~70 deg per frame); both thigh elevations 40 deg (a brief pike). Toes pointed; all other
    variables stay 0.
    """
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 282.0, "linear"),
        "tilt": ramp(0.3, 0.65, 0.0, 6.0),
        "twist": ramp(0.4, 0.95, 0.0, 175.0),
        **_pair("arm_abduction", ramp(0.15, 0.5, 170.0, 40.0)),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.3, 40.0), (0.6, 0.0)))),
    }
    return FlightSpec("half-twist", 11, 12.5, prof, (0.0, 0.0, 1.3), (0.0, 0.0, None),
                      {"pelvis_vertical": 0.79, "pelvis_ap": 0.98, "pelvis_lateral": 0.010},
                      description=half_twist.__doc__.split("\n")[0])  # fmt: skip


def star_jump() -> FlightSpec:
    """Star jump: 37 fields at 50 Hz, 15 variables (6 pelvis; arm abduction, elbow flexion,
    thigh abduction and knee flexion on both sides; abdomen flexion)."""
    prof = {
        "somersault": ramp(0.0, 1.0, -3.0, 6.0), "tilt": ramp(0.2, 0.8, 0.0, 2.0),
        "twist": ramp(0.1, 0.9, 0.0, 5.0),
        "abdomen_flexion": Profile(((0.0, 5.0), (0.45, 0.0), (1.0, 10.0))),
        **_pair("arm_abduction", Profile(((0.0, 20.0), (0.45, 160.0), (0.95, 20.0)))),
        **_pair("forearm_elevation", Profile(((0.0, 15.0), (0.45, 0.0), (0.95, 15.0)))),
        **_pair("thigh_abduction", Profile(((0.05, 0.0), (0.45, 45.0), (0.9, 0.0)))),
        **_pair("calf_elevation", Profile(((0.0, 10.0), (0.3, 0.0), (0.8, 0.0), (1.0, 20.0)))),
    }  # fmt: skip
    return FlightSpec("star-jump", 37, 50.0, prof, (0.0, 0.0, 1.1), (0.3, 0.02, None),
                      description=star_jump.__doc__.split("\n")[0])  # fmt: skip


def piked() -> FlightSpec:
    """Piked forward somersault: 43 fields at 50 Hz, 20 variables (6 pelvis; abdomen and
    head flexion; arm elevation and abduction, elbow, hip, knee and ankle flexion on both
    sides)."""
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 330.0, "cosine"), "tilt": ramp(0.1, 0.9, 0.0, 3.0),
        "twist": ramp(0.1, 0.9, 0.0, -4.0),
        "abdomen_flexion": Profile(((0.0, 0.0), (0.35, 25.0), (0.8, 0.0))),
        "head_flexion": Profile(((0.0, 0.0), (0.35, 30.0), (0.85, 0.0))),
        **_pair("arm_elevation", Profile(((0.0, 170.0), (0.35, 60.0), (0.85, 90.0)))),
        **_pair("arm_abduction", Profile(((0.0, 10.0), (0.35, 20.0), (0.85, 30.0)))),
        **_pair("forearm_elevation", Profile(((0.0, 0.0), (0.35, 20.0), (0.85, 0.0)))),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.35, 110.0), (0.8, 10.0)))),
        **_pair("calf_elevation", Profile(((0.0, 0.0), (0.35, 5.0), (0.8, 0.0), (1.0, 20.0)))),
        **_pair("foot_elevation", Profile(((0.0, 0.0), (0.8, 0.0), (1.0, 30.0)))),
    }  # fmt: skip
    return FlightSpec("piked", 43, 50.0, prof, (0.0, 0.0, 1.15), (1.2, 0.0, None),
                      description=piked.__doc__.split("\n")[0])  # fmt: skip


def twisting() -> FlightSpec:
    """Half-twisting forward somersault: 45 fields at 50 Hz, 14 variables (6 pelvis; arm
    abduction and elevation, hip flexion on both sides; abdomen and head flexion)."""
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 320.0, "linear"),
        "tilt": Profile(((0.15, 0.0), (0.5, 8.0), (0.9, 2.0))),
        "twist": ramp(0.25, 0.85, 0.0, 180.0),
        "abdomen_flexion": Profile(((0.0, 0.0), (0.2, 15.0), (0.5, 0.0))),
        "head_flexion": Profile(((0.0, 0.0), (0.2, 20.0), (0.6, 0.0))),
        "l_arm_abduction": Profile(((0.05, 170.0), (0.4, 20.0), (0.9, 60.0))),
        "r_arm_abduction": Profile(((0.05, 170.0), (0.45, 15.0), (0.9, 60.0))),
        **_pair("arm_elevation", Profile(((0.0, 0.0), (0.3, 20.0), (0.7, 0.0)))),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.2, 25.0), (0.5, 0.0), (1.0, 20.0)))),
    }  # fmt: skip
    return FlightSpec("twisting", 45, 50.0, prof, (0.0, 0.0, 1.2), (1.0, 0.0, None),
                      description=twisting.__doc__.split("\n")[0])  # fmt: skip


#: Preset name -> FlightSpec builder.
PRESETS = {"half-twist": half_twist, "star-jump": star_jump, "piked": piked, "twisting": twisting}


def preset(name: str) -> FlightSpec:
    """The :class:`FlightSpec` of a preset; an unknown name is an :class:`InputError`."""
    if name not in PRESETS:
        raise InputError(f"--motion: unknown preset {name!r} (presets: {', '.join(PRESETS)})")
    return PRESETS[name]()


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
    from ..io.files import read_table_csv

    path = Path(path)
    header, rows = read_table_csv(path)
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
    for i, row in enumerate(rows):
        where = f"{path}: row {i + 2}"
        try:
            frames.append(int(row["frame"]))
        except (TypeError, ValueError):
            raise InputError(f"{where}: frame: expected an integer, got {row['frame']!r}") from None
        for col in header:
            if col == "frame":
                continue
            try:
                value = float(row[col])
            except (TypeError, ValueError):
                raise InputError(f"{where}: {col}: expected a number, got {row[col]!r}") from None
            if not math.isfinite(value):
                raise InputError(f"{where}: {col}: must be finite, got {row[col]!r}")
            if col == "time_s":
                times.append(value)
            else:
                disp[i, cols[_column_variable(col, var)]] = value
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

