"""BVH motion files (Biovision hierarchy): the skeleton, its channels and forward kinematics.

A BVH file has two parts. ``HIERARCHY``: a tree of joints, each with an ``OFFSET`` (its
origin in the parent's frame, file units) and ``CHANNELS`` (the names and order of the
values it takes each frame: ``Xposition Yposition Zposition`` and ``Xrotation Yrotation
Zrotation`` in any order), and ``End Site`` leaves with an offset only. ``MOTION``:
``Frames: N``, ``Frame Time: SECONDS`` and then one line of numbers per frame, the channels
of every joint in the order the hierarchy lists them (rotations in degrees).

Forward kinematics (:meth:`Bvh.positions`): a joint's frame in its parent's is the
translation ``offset + (its position channels)`` followed by its rotation channels applied
in the order listed, each about the joint's own (already rotated) axis: for
``Zrotation Yrotation Xrotation`` the rotation is ``Rz(z) Ry(y) Rx(x)`` (the convention of
the format's readers, e.g. the CMU conversions). A child's world frame is its parent's
times its own.

Units and axes are the file's: many files are Y-up (CMU, Motionbuilder), and the CMU
conversions measure lengths in the original ASF units, 0.45 inch (``CMU_METRES_PER_UNIT``
= 0.0254 / 0.45 m). :func:`to_landmarks` converts to mitrack's lab frame (x forward, y left,
z up; the rule of TRC files in :mod:`mitrack.io.landmarks`: file (X, Y, Z) = lab (y, z, x)
for a Y-up file) and metres.

Every bad file is an :class:`~mitrack.io.errors.InputError` naming the file and the line.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .validate import parse_number

__all__ = ["BvhJoint", "Bvh", "read_bvh", "to_landmarks", "to_lab", "CMU_METRES_PER_UNIT", "END_SUFFIX"]

#: Metres per length unit of the CMU database's ASF/AMC files and their BVH conversions.
CMU_METRES_PER_UNIT = 0.0254 / 0.45
#: Suffix of an End Site's point name (``Head`` + ``_end``).
END_SUFFIX = "_end"
_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy.

    Attributes
    ----------
    name : str
    parent : int
        Index of the parent joint (-1 for the root).
    offset : ndarray, shape (3,)
        Origin in the parent's frame, file units.
    channels : tuple of str
        Channel names in the file's order (a subset of ``Xposition ... Zrotation``).
    end : ndarray, shape (3,), or None
        Offset of the joint's End Site (file units), if it has one.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple
    end: np.ndarray | None = None


@dataclass(frozen=True)
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    joints : tuple of BvhJoint
        In the file's order (a parent before its children).
    frame_time : float
        Seconds per frame as the file states it.
    motion : ndarray, shape (F, C)
        Channel values per frame (file units, degrees), columns in the joints' order.
    source : str
        The file, for messages.
    """

    joints: tuple
    frame_time: float
    motion: np.ndarray
    source: str = ""

    @property
    def names(self) -> tuple:
        """Point names of :meth:`positions`: every joint, then ``<joint>_end`` for each End Site."""
        return tuple(j.name for j in self.joints) + tuple(j.name + END_SUFFIX for j in self.joints
                                                            if j.end is not None)  # fmt: skip

    def transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotation and origin of every joint's frame, each frame.

        Returns
        -------
        R : ndarray, shape (F, J, 3, 3)
            Joint frame to file axes.
        p : ndarray, shape (F, J, 3)
            Joint origins, file units and axes.
        """
        F = len(self.motion)
        R = np.zeros((len(self.joints), F, 3, 3))
        p = np.zeros((len(self.joints), F, 3))
        col = 0
        for k, j in enumerate(self.joints):
            local_p = np.broadcast_to(j.offset, (F, 3)).copy()
            local_R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
            for ch in j.channels:
                v = self.motion[:, col]
                col += 1
                axis = "XYZ".index(ch[0])
                if ch.endswith("position"):
                    local_p[:, axis] += v
                else:
                    local_R = local_R @ _axis_rotation(axis, np.radians(v))
            if j.parent < 0:
                R[k], p[k] = local_R, local_p
            else:
                R[k] = R[j.parent] @ local_R
                p[k] = p[j.parent] + np.einsum("fij,fj->fi", R[j.parent], local_p)
        return R.transpose(1, 0, 2, 3), p.transpose(1, 0, 2)

    def positions(self) -> np.ndarray:
        """World positions of every joint and End Site, each frame.

        Returns
        -------
        ndarray, shape (F, P, 3)
            File units and axes; points in :attr:`names` order.
        """
        R, p = self.transforms()
        ends = [p[:, k] + np.einsum("fij,j->fi", R[:, k], j.end)
                for k, j in enumerate(self.joints) if j.end is not None]  # fmt: skip
        return np.concatenate([p] + [e[:, None] for e in ends], axis=1)


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` (radians, shape (F,)) about coordinate axis ``axis``: (F, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((len(angle), 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic: Ry turns z towards x, as Rx turns y towards z
    out[:, axis, axis] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


# ---------------------------------------------------------------------------- reading
class _Tokens:
    """Whitespace-separated tokens with their line numbers, for messages."""

    def __init__(self, text: str, path: Path):
        self.items = [(n, t) for n, line in enumerate(text.splitlines(), 1) for t in line.split()]
        self.i = 0
        self.path = path

    def line(self) -> int:
        return self.items[min(self.i, len(self.items) - 1)][0] if self.items else 1

    def next(self, what: str) -> str:
        if self.i >= len(self.items):
            raise InputError(f"{self.path}: unexpected end of file (expected {what})")
        self.i += 1
        return self.items[self.i - 1][1]

    def expect(self, word: str) -> None:
        got = self.next(repr(word))
        if got != word:
            raise InputError(f"{self.path}: line {self.items[self.i - 1][0]}: expected {word!r}, got {got!r}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        return parse_number(tok, f"{self.path}: line {self.items[self.i - 1][0]}: {what}")


def _joint(tok: _Tokens, name: str, parent: int, joints: list) -> None:
    """Parse one ``{ OFFSET ... CHANNELS ... (JOINT | End Site)* }`` block into ``joints``."""
    tok.expect("{")
    tok.expect("OFFSET")
    offset = np.array([tok.number(f"{name}: OFFSET") for _ in range(3)])
    tok.expect("CHANNELS")
    line = tok.line()
    n = tok.number(f"{name}: CHANNELS count")
    if n != int(n) or not 0 <= n <= 6:
        raise InputError(f"{tok.path}: line {line}: {name}: CHANNELS count must be 0 to 6, got {n:g}")
    channels = tuple(tok.next(f"{name}: channel name") for _ in range(int(n)))
    bad = [c for c in channels if c not in _CHANNELS]
    if bad or len(set(channels)) != len(channels):
        raise InputError(f"{tok.path}: line {line}: {name}: bad channels {' '.join(channels)} "
                         f"(each of {', '.join(_CHANNELS)} at most once)")  # fmt: skip
    me = len(joints)
    joints.append(BvhJoint(name, parent, offset, channels))
    while True:
        word = tok.next(f"JOINT, End Site or '}}' in {name}")
        if word == "}":
            return
        if word == "JOINT":
            _joint(tok, tok.next("joint name"), me, joints)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            end = np.array([tok.number(f"{name}: End Site OFFSET") for _ in range(3)])
            tok.expect("}")
            j = joints[me]
            joints[me] = BvhJoint(j.name, j.parent, j.offset, j.channels, end)
        else:
            raise InputError(f"{tok.path}: line {tok.items[tok.i - 1][0]}: expected JOINT, End Site or '}}' "
                             f"in {name}, got {word!r}")  # fmt: skip


def read_bvh(path: str | os.PathLike) -> Bvh:
    """Read a BVH file (module docstring).

    Raises
    ------
    InputError
        Naming the file and line: a missing file, a malformed hierarchy (unknown keyword,
        bad channel list, repeated joint name), a frame count or frame time that is not
        positive, a frame line with more or fewer numbers than the channels, or a value that
        is not a finite number.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a BVH text file ({exc})") from None
    head, sep, body = text.partition("MOTION")
    if not sep:
        raise InputError(f"{path}: no MOTION section (not a BVH file?)")
    tok = _Tokens(head, path)
    tok.expect("HIERARCHY")
    tok.expect("ROOT")
    joints: list[BvhJoint] = []
    _joint(tok, tok.next("root name"), -1, joints)
    if tok.i < len(tok.items):
        raise InputError(f"{path}: line {tok.line()}: unexpected {tok.items[tok.i][1]!r} after the hierarchy")
    names = [j.name for j in joints]
    for n in names:
        if names.count(n) > 1:
            raise InputError(f"{path}: joint {n!r} appears twice in the hierarchy")
    first = head.count("\n") + 1  # line number of the MOTION keyword
    lines = body.splitlines()
    header = [(first + k, line.split()) for k, line in enumerate(lines[:3])]
    if len(header) < 3 or header[1][1][:1] != ["Frames:"] or header[2][1][:2] != ["Frame", "Time:"]:
        raise InputError(f"{path}: line {first + 1}: expected 'Frames: N' and 'Frame Time: SECONDS' after MOTION")
    n_frames = _header_number(header[1][1][1:], path, header[1][0], "Frames")
    frame_time = _header_number(header[2][1][2:], path, header[2][0], "Frame Time")
    if n_frames != int(n_frames):
        raise InputError(f"{path}: line {header[1][0]}: Frames: expected an integer, got {n_frames:g}")
    n_ch = sum(len(j.channels) for j in joints)
    rows = [(first + 3 + k, line.split()) for k, line in enumerate(lines[3:]) if line.strip()]
    if len(rows) != int(n_frames):
        raise InputError(f"{path}: Frames: {int(n_frames)} stated, {len(rows)} frame lines follow")
    motion = np.zeros((len(rows), n_ch))
    for k, (line, cells) in enumerate(rows):
        if len(cells) != n_ch:
            raise InputError(f"{path}: line {line}: {len(cells)} values, the hierarchy has {n_ch} channels")
        motion[k] = [parse_number(c, f"{path}: line {line}") for c in cells]
    return Bvh(tuple(joints), frame_time, motion, str(path))


def _header_number(cells: list, path: Path, line: int, what: str) -> float:
    if len(cells) != 1:
        raise InputError(f"{path}: line {line}: {what}: expected one positive number, got {' '.join(cells)!r}")
    return parse_number(cells[0], f"{path}: line {line}: {what}", positive=True)


# ---------------------------------------------------------------------------- to the lab
def to_landmarks(bvh: Bvh, metres_per_unit: float, up: str = "y", rate_hz: float | None = None,
                 frames=None):  # fmt: skip
    """The joints and End Sites of a BVH file as 3D landmarks in the lab frame.

    Parameters
    ----------
    bvh : Bvh
    metres_per_unit : float
        Length of one file unit in metres (:data:`CMU_METRES_PER_UNIT` for the CMU files,
        0.01 for centimetres).
    up : {'y', 'z'}
        The file's up axis: ``'y'`` maps file (X, Y, Z) to lab (y, z, x) (a right-handed
        relabelling: a Y-up file whose performer faces +Z faces lab +x); ``'z'`` keeps the axes.
    rate_hz : float, optional
        Frames per second; default ``1 / frame_time``. (Some conversions state a rate that
        is not the capture's: the CMU BVH files all say 120 Hz.)
    frames : sequence of int, optional
        Frame numbers (0 = the first frame line) to keep; default all.

    Returns
    -------
    mitrack.io.landmarks.Landmarks
        Names :attr:`Bvh.names`, metres, frame numbers as in the file, times ``frame / rate``.
    """
    from .landmarks import Landmarks

    if not (np.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise InputError(f"to_landmarks(): metres_per_unit must be positive, got {metres_per_unit!r}")
    if up not in ("y", "z"):
        raise InputError(f"to_landmarks(): up must be 'y' or 'z', got {up!r}")
    rate = 1.0 / bvh.frame_time if rate_hz is None else float(rate_hz)
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(f"to_landmarks(): rate_hz must be positive, got {rate_hz!r}")
    idx = np.arange(len(bvh.motion)) if frames is None else np.asarray(list(frames), int)
    if idx.size == 0 or idx.min() < 0 or idx.max() >= len(bvh.motion):
        raise InputError(f"{bvh.source}: frames must lie in 0..{len(bvh.motion) - 1}")
    sub = Bvh(bvh.joints, bvh.frame_time, bvh.motion[idx], bvh.source)
    return Landmarks(bvh.names, idx, idx / rate, to_lab(sub.positions(), metres_per_unit, up), rate, bvh.source)


def to_lab(xyz: np.ndarray, metres_per_unit: float, up: str = "y") -> np.ndarray:
    """File coordinates (..., 3) in file units to lab coordinates in metres (:func:`to_landmarks`)."""
    out = np.asarray(xyz, float) * metres_per_unit
    return out[..., [2, 0, 1]] if up == "y" else out
