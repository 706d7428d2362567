"""3D landmarks: named points per frame in the lab frame, and their files.

A :class:`Landmarks` holds ``xyz`` (T, M, 3) in metres in mitrack's lab frame (x forward, y
left, z up), NaN where a landmark is missing in a frame. Readers of TRC, C3D and CSV files and
the matching writers convert into and out of it; the names are the file's until a name map
(:mod:`mitrack.body.landmark_names`) turns them into the body's points
(:mod:`mitrack.body.points`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Landmarks"]


@dataclass(frozen=True)
class Landmarks:
    """Named 3D points per frame.

    Attributes
    ----------
    names : tuple of str
        Landmark names, in the file's order (M of them).
    frames : ndarray of int, shape (T,)
        Frame numbers.
    times : ndarray of float, shape (T,)
        Seconds.
    xyz : ndarray of float, shape (T, M, 3)
        Positions in the lab frame, metres; NaN where missing.
    rate_hz : float
        Frames per second.
    source : str
        Where they came from (a file path, or a description), for messages.
    """

    names: tuple
    frames: np.ndarray
    times: np.ndarray
    xyz: np.ndarray
    rate_hz: float
    source: str = ""

    def __post_init__(self):
        xyz = np.asarray(self.xyz, float)
        T = len(self.frames)
        if xyz.shape != (T, len(self.names), 3) or len(self.times) != T:
            raise ValueError(f"Landmarks(): xyz has shape {xyz.shape}, expected ({T}, {len(self.names)}, 3) "
                             f"with {len(self.times)} times")  # fmt: skip
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"Landmarks(): repeated names in {self.names}")

    def index(self, name: str) -> int:
        """Column of ``name``; a :class:`KeyError` naming the source if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.source or 'landmarks'}: no landmark {name!r}") from None

    def point(self, name: str) -> np.ndarray:
        """Positions of one landmark, shape (T, 3), metres (NaN where missing)."""
        return np.asarray(self.xyz, float)[:, self.index(name)]
