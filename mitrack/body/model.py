"""Body models read from data files (``scenes/bodies/*.toml``).

A body is a kinematic tree of segments. Each segment has its own frame, parallel to the
lab frame at the zero pose (standing upright, facing +X, arms hanging by the sides, toes
pointed down in line with the calves as in Yeadon's model), with its origin at the
segment's proximal joint centre. Geometry is attached to segments either as ellipsoids
(the tracking model: 33 ellipsoids on 18 segments, after Yeadon, Trewartha & Knight 2004)
or as lofted stadium cross-sections (a smooth "truth" body for synthetic data).

The file format is documented in ``docs/formats.md``; every field is validated and an
error names the file and the field.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..io.toml import InputError, Table, load_toml, resolve_path
from .pose import KINDS, PoseVariable, VariableTable

GROUPS = ("pelvis", "trunk", "head", "arms", "legs")


@dataclass(frozen=True)
class Segment:
    """A rigid body segment.

    Attributes
    ----------
    name : str
    parent : int
        Index of the parent segment, -1 for the root.
    origin : ndarray, shape (3,)
        Joint centre (segment origin) in the parent's frame at the zero pose, metres.
    mass : float
        Kilograms (0 when unknown).
    com : ndarray, shape (3,)
        Mass centre in the segment frame, metres.
    """

    name: str
    parent: int
    origin: np.ndarray
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid solid fixed to a segment.

    Attributes
    ----------
    name : str
    segment : int
        Index of the segment it belongs to.
    centre : ndarray, shape (3,)
        Centre in the segment frame, metres.
    semi_axes : ndarray, shape (3,)
        Semi-axis lengths along the ellipsoid's own axes, metres.
    rotation : ndarray, shape (3, 3)
        Ellipsoid axes in the segment frame (columns).
    colour : ndarray, shape (3,)
        Diffuse reflectance, linear sRGB in [0, 1].
    """

    name: str
    segment: int
    centre: np.ndarray
    semi_axes: np.ndarray
    rotation: np.ndarray
    colour: np.ndarray


@dataclass(frozen=True)
class Loft:
    """A smooth tube through stadium cross-sections, fixed to a segment.

    Attributes
    ----------
    name : str
    segment : int
    start : ndarray, shape (3,)
        Point of station ``s = 0`` in the segment frame, metres.
    direction : ndarray, shape (3,)
        Unit direction of the station axis in the segment frame.
    stations : ndarray, shape (K, 3)
        ``(s, half_depth_x, half_width_y)`` per station, metres: distance along the axis and
        the half-extents of a stadium cross-section (its rounded ends have the radius of the
        smaller half-extent). The tube is closed by caps at both ends.
    colour : ndarray, shape (3,)
    """

    name: str
    segment: int
    start: np.ndarray
    direction: np.ndarray
    stations: np.ndarray
    colour: np.ndarray


@dataclass(frozen=True)
class BodyModel:
    """A body: segments, geometry and pose variables.

    Attributes
    ----------
    name : str
    segments : list of Segment
        Parents always precede their children.
    ellipsoids : list of Ellipsoid
    lofts : list of Loft
    variables : VariableTable
    path : Path or None
        File it was read from.
    """

    name: str
    segments: list[Segment]
    ellipsoids: list[Ellipsoid]
    lofts: list[Loft]
    variables: VariableTable
    path: Path | None = None
    description: str = ""

    @property
    def segment_names(self) -> list[str]:
        return [s.name for s in self.segments]

    def segment_index(self, name: str) -> int:
        for i, s in enumerate(self.segments):
            if s.name == name:
                return i
        raise InputError(f"{self.path}: unknown segment {name!r}")

    @property
    def mass(self) -> float:
        return float(sum(s.mass for s in self.segments))

    def ancestors(self, index: int) -> list[int]:
        """Indices of a segment's ancestors, nearest first."""
        out = []
        p = self.segments[index].parent
        while p >= 0:
            out.append(p)
            p = self.segments[p].parent
        return out

    def segments_for_variables(self, names) -> list[int]:
        """Segments moved by ``names`` plus all their ancestors (sorted indices).

        These are the segments drawn at a tracking stage (Yeadon et al. 2004).
        """
        keep = set()
        for n in names:
            i = self.segment_index(self.variables[n].segment)
            keep.add(i)
            keep.update(self.ancestors(i))
        return sorted(keep)

    def joint_variables(self, segment: int) -> list[int]:
        """Pose-vector indices of the joint angles of a segment, in application order."""
        name = self.segments[segment].name
        return [i for i, v in enumerate(self.variables) if v.segment == name and v.kind == "joint"]


# ---------------------------------------------------------------------------- reading
_BODY_KEYS = ("name", "description", "source", "mass", "measurements")
_SEGMENT_KEYS = ("name", "parent", "origin", "mass", "com", "description")
_ELLIPSOID_KEYS = ("name", "segment", "centre", "semi_axes", "rotation", "colour")
_LOFT_KEYS = ("name", "segment", "start", "direction", "stations", "colour")
_VARIABLE_KEYS = (
    "name", "segment", "kind", "axis", "lower", "upper", "group", "description"
)  # fmt: skip


def _colour(t: Table, key: str = "colour") -> np.ndarray:
    c = np.array(t.vec(key, 3))
    if np.any(c < 0) or np.any(c > 1):
        raise t.error(key, f"reflectance must lie in [0, 1], got {c.tolist()}")
    return c


def _unit_axis(t: Table, key: str) -> np.ndarray:
    a = np.array(t.vec(key, 3))
    n = np.linalg.norm(a)
    if n < 1e-12:
        raise t.error(key, "axis must not be zero")
    if abs(n - 1.0) > 1e-6:
        raise t.error(key, f"axis must be a unit vector, got length {n:.6g}")
    return a / n


def _read_segments(top: Table) -> tuple[list[Segment], dict[str, int]]:
    """The ``[[segment]]`` tables: parents must come first, exactly one root.

    Returns the segments in file order and a map from segment name to index.
    """
    segments: list[Segment] = []
    names: dict[str, int] = {}
    for t in top.subs("segment"):
        t.check_keys(_SEGMENT_KEYS, ("name", "origin"))
        name = t.str("name")
        if name in names:
            raise t.error("name", f"duplicate segment {name!r}")
        parent_name = t.str("parent", default="")
        if parent_name == "":
            if any(s.parent < 0 for s in segments):
                raise t.error("parent", "a second root segment (only one may lack a parent)")
            parent = -1
        elif parent_name not in names:
            raise t.error("parent", f"unknown parent {parent_name!r} (parents must be listed before)")
        else:
            parent = names[parent_name]
        mass = t.num("mass", default=0.0, minimum=0.0)
        segments.append(Segment(name, parent, np.array(t.vec("origin", 3)), mass, np.array(t.vec("com", 3, (0, 0, 0)))))
        names[name] = len(segments) - 1
    if not segments or segments[0].parent != -1:
        raise top.error("segment", "the first segment must be the root (no parent)")
    return segments, names


def _segment_ref(t: Table, names: dict[str, int]) -> int:
    """The index of the segment a table's ``segment`` key names; unknown names are an error."""
    s = t.str("segment")
    if s not in names:
        raise t.error("segment", f"unknown segment {s!r}")
    return names[s]


def _read_ellipsoids(top: Table, names: dict[str, int]) -> list[Ellipsoid]:
    """The ``[[ellipsoid]]`` tables (semi-axes in m, rotation as a rotation vector in rad)."""
    ellipsoids = []
    for t in top.subs("ellipsoid"):
        t.check_keys(_ELLIPSOID_KEYS, ("segment", "centre", "semi_axes", "colour"))
        axes = np.array(t.vec("semi_axes", 3))
        if np.any(axes <= 0):
            raise t.error("semi_axes", f"semi-axes must be positive, got {axes.tolist()}")
        rot = Rotation.from_rotvec(t.vec("rotation", 3, (0, 0, 0))).as_matrix()
        ellipsoids.append(
            Ellipsoid(
                t.str("name", default=f"ellipsoid{len(ellipsoids)}"),
                _segment_ref(t, names),
                np.array(t.vec("centre", 3)),
                axes,
                rot,
                _colour(t),
            )
        )
    return ellipsoids


def _read_lofts(top: Table, names: dict[str, int]) -> list[Loft]:
    """The ``[[loft]]`` tables: stations are ``[s, half_depth, half_width]`` rows (m), s increasing."""
    lofts = []
    for t in top.subs("loft"):
        t.check_keys(_LOFT_KEYS, ("segment", "stations", "colour"))
        st = t.get("stations")
        try:
            stations = np.array(st, dtype=float)
        except (TypeError, ValueError):
            raise t.error("stations", "expected a list of [s, half_depth, half_width]") from None
        if stations.ndim != 2 or stations.shape[1] != 3 or len(stations) < 2:
            raise t.error("stations", "expected at least two [s, half_depth, half_width] rows")
        if np.any(stations[:, 1:] < 0) or np.any(np.diff(stations[:, 0]) <= 0):
            raise t.error("stations", "half-extents must be >= 0 and s strictly increasing")
        lofts.append(
            Loft(
                t.str("name", default=f"loft{len(lofts)}"),
                _segment_ref(t, names),
                np.array(t.vec("start", 3, (0, 0, 0))),
                _unit_axis(t, "direction") if t.has("direction") else np.array([0, 0, -1.0]),
                stations,
                _colour(t),
            )
        )
    return lofts


def _read_variables(top: Table, segments: list[Segment], names: dict[str, int]) -> list[PoseVariable]:
    """The ``[[variable]]`` tables; bounds in the file are m (translation) or deg, returned in m or rad."""
    variables = []
    seen = set()
    for t in top.subs("variable"):
        t.check_keys(_VARIABLE_KEYS, ("name", "segment", "kind", "axis", "lower", "upper"))
        name = t.str("name")
        if name in seen:
            raise t.error("name", f"duplicate variable {name!r}")
        seen.add(name)
        kind = t.str("kind", choices=KINDS)
        seg = _segment_ref(t, names)
        if kind in ("translation", "orientation") and segments[seg].parent != -1:
            raise t.error("kind", f"{kind} variables belong to the root segment only")
        if kind == "joint" and segments[seg].parent == -1:
            raise t.error("kind", "the root segment has no joint angles")
        scale = 1.0 if kind == "translation" else math.pi / 180.0  # file: m and deg
        lower, upper = t.num("lower") * scale, t.num("upper") * scale
        if not lower < upper:
            raise t.error("upper", f"upper bound must exceed lower ({lower} >= {upper})")
        group = t.str("group", default="pelvis" if segments[seg].parent < 0 else "trunk")
        if group not in GROUPS:
            raise t.error("group", f"{group!r} is not one of {', '.join(GROUPS)}")
        variables.append(
            PoseVariable(
                name, segments[seg].name, kind, tuple(_unit_axis(t, "axis")), lower, upper,
                group, t.str("description", default=""),
            )
        )  # fmt: skip
    return variables


def load_body(path: str | os.PathLike) -> BodyModel:
    """Read and validate a body file.

    Parameters
    ----------
    path : str or Path
        A body TOML file; ``scenes/bodies/NAME.toml`` names a body shipped with mitrack
        (:func:`mitrack.io.toml.resolve_path`).

    Raises
    ------
    InputError
        Naming the file and the field for any invalid content.
    """
    path = resolve_path(path)
    top = Table(load_toml(path), path)
    top.check_keys(("body", "segment", "ellipsoid", "loft", "variable"), ("body", "segment"))
    head = top.sub("body")
    head.check_keys(_BODY_KEYS, ("name",))

    segments, names = _read_segments(top)
    ellipsoids = _read_ellipsoids(top, names)
    lofts = _read_lofts(top, names)
    if not ellipsoids and not lofts:
        raise top.error("ellipsoid", "a body needs ellipsoids or lofts")
    variables = _read_variables(top, segments, names)
    if not variables:
        raise top.error("variable", "a body needs pose variables")
    return BodyModel(
        head.str("name"),
        segments,
        ellipsoids,
        lofts,
        VariableTable(variables),
        Path(path),
        head.str("description", default=""),
    )


def default_body_path(smooth: bool = False) -> Path:
    """The shipped default body (``reference-male``), or its smooth truth twin."""
    from ..io.toml import scenes_dir

    path = scenes_dir() / "bodies" / "reference-male.toml"
    return smooth_twin_path(path) if smooth else path


def smooth_twin_path(path: str | os.PathLike) -> Path:
    """Where the smooth twin of the tracking body file ``path`` is: ``<stem>-smooth.toml``
    beside it, as :func:`mitrack.body.derive.write_bodies` writes the two (it may not exist)."""
    path = Path(path)
    return path.with_name(path.stem + "-smooth.toml")
