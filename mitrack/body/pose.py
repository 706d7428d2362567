"""The pose-variable table and pose vectors.

A pose is a flat numpy vector ``q`` of shape ``(n_variables,)`` in *internal* units
(metres for translations, radians for angles), ordered as the body file lists the
variables. People read and write *display* units (metres and degrees) in CSV files;
:meth:`VariableTable.to_display` and :meth:`VariableTable.from_display` convert.

Variable kinds
--------------
``translation``
    Position of the root segment's origin (the pelvis: mid-point of the hip joint centres)
    along a lab axis, metres.
``orientation``
    Whole-body orientation of the root segment: rotations about body-fixed axes applied in
    table order (somersault, tilt, twist as in Yeadon 1990), radians.
``joint``
    Rotation of a segment relative to its parent about a parent-fixed axis (at the zero
    pose all segment frames are parallel to the lab frame), applied in table order within
    the segment, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..io.toml import InputError

KINDS = ("translation", "orientation", "joint")
UNITS = {"translation": "m", "orientation": "rad", "joint": "rad"}
DISPLAY_UNITS = {"m": "m", "rad": "deg"}


@dataclass(frozen=True)
class PoseVariable:
    """One pose variable.

    Attributes
    ----------
    name : str
        Stable identifier (``pelvis_ap``, ``l_arm_abduction``, ...).
    segment : str
        Segment the variable moves.
    kind : str
        ``translation``, ``orientation`` or ``joint``.
    axis : tuple of float, shape (3,)
        Unit axis: lab axis for translations, body-/parent-fixed rotation axis otherwise.
    lower, upper : float
        Bounds in internal units (m or rad).
    group : str
        Body region used by default stage plans (``pelvis``, ``trunk``, ``head``, ``arms``,
        ``legs``).
    description : str
        Meaning and sign convention, for people.
    """

    name: str
    segment: str
    kind: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    group: str = ""
    description: str = ""

    @property
    def unit(self) -> str:
        """Internal unit: ``m`` or ``rad``."""
        return UNITS[self.kind]

    @property
    def display_unit(self) -> str:
        """Unit in tables people read: ``m`` or ``deg``."""
        return DISPLAY_UNITS[self.unit]

    @property
    def is_angle(self) -> bool:
        return self.kind != "translation"


class VariableTable:
    """The ordered table of pose variables of a body.

    Parameters
    ----------
    variables : list of PoseVariable
        In the order of the pose vector.
    """

    def __init__(self, variables: list[PoseVariable]):
        self.variables = list(variables)
        self.index = {}
        for i, v in enumerate(self.variables):
            if v.name in self.index:
                raise ValueError(f"VariableTable(): duplicate variable {v.name!r}")
            self.index[v.name] = i

    def __len__(self) -> int:
        return len(self.variables)

    def __iter__(self):
        return iter(self.variables)

    def __getitem__(self, name: str) -> PoseVariable:
        return self.variables[self.index[name]]

    def __contains__(self, name: str) -> bool:
        return name in self.index

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    def indices(self, names, where: str = "") -> np.ndarray:
        """Positions of ``names`` in the pose vector; unknown names are an InputError."""
        out = []
        for n in names:
            if n not in self.index:
                raise InputError(f"{where or 'variables'}: unknown pose variable {n!r}")
            out.append(self.index[n])
        return np.asarray(out, dtype=np.int64)

    def zeros(self) -> np.ndarray:
        """The zero pose (standing, arms by the sides), shape (n,)."""
        return np.zeros(len(self))

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.variables])

    def scale_to_display(self) -> np.ndarray:
        """Factor internal -> display units per variable (1 or 180/pi), shape (n,)."""
        return np.array([180.0 / math.pi if v.is_angle else 1.0 for v in self.variables])

    def to_display(self, q: np.ndarray) -> np.ndarray:
        """Internal units -> metres and degrees. ``q`` shape (..., n)."""
        return np.asarray(q, float) * self.scale_to_display()

    def from_display(self, values: np.ndarray) -> np.ndarray:
        """Metres and degrees -> internal units. ``values`` shape (..., n)."""
        return np.asarray(values, float) / self.scale_to_display()

    def pack(self, values: dict, base: np.ndarray | None = None, display: bool = False):
        """Dict ``{name: value}`` -> pose vector (missing names keep ``base`` or 0).

        Parameters
        ----------
        values : dict
            Variable values, internal units unless ``display``.
        base : ndarray, shape (n,), optional
            Pose to start from.
        display : bool
            Values are in metres and degrees.
        """
        q = self.zeros() if base is None else np.array(base, dtype=float)
        scale = self.scale_to_display()
        for name, value in values.items():
            i = self.indices([name])[0]
            q[i] = float(value) / scale[i] if display else float(value)
        return q

    def unpack(self, q: np.ndarray, display: bool = False) -> dict:
        """Pose vector -> ``{name: value}`` (metres and degrees when ``display``)."""
        q = self.to_display(q) if display else np.asarray(q, float)
        return {v.name: float(q[i]) for i, v in enumerate(self.variables)}

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clip a pose to the variables' bounds."""
        return np.clip(q, self.lower, self.upper)

    def out_of_bounds(self, q: np.ndarray) -> list[str]:
        """Names of variables outside their bounds (small tolerance)."""
        q = np.asarray(q, float)
        bad = (q < self.lower - 1e-9) | (q > self.upper + 1e-9)
        return [self.variables[i].name for i in np.flatnonzero(bad)]
