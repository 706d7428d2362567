"""Calibrated pinhole cameras: OpenCV conventions, checks, Mitsuba sensors.

Camera files (Calib.toml, OpenCV YAML, DLT) are read and written by :mod:`mitrack.calibration.files`.

Frames and units
----------------
World (lab) frame: metres, right-handed, Z up (see ``docs/conventions.md``).
Camera frame (OpenCV): +X right, +Y down, +Z forward (viewing direction).
A world point ``X`` maps to camera coordinates ``R @ X + t``; pixel coordinates have their
origin at the centre of the top-left pixel, v down.

The Mitsuba ``perspective`` sensor looks along +Z with +X left and +Y up, and its film
addresses pixel *corners*; :meth:`Camera.mitsuba_sensor` applies the verified conversion
(``to_world = inv([R t]) @ diag(-1, -1, 1, 1)``, principal point offsets with +0.5 px).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..io.toml import InputError, Table

#: Largest ``|R^T R - I|`` accepted for a rotation matrix read from a file.
ROTATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Camera:
    """One calibrated camera.

    Attributes
    ----------
    name : str
        Identifier, unique within a rig.
    size : tuple of int
        Image ``(width, height)`` in pixels.
    matrix : ndarray, shape (3, 3)
        Intrinsic matrix K (pixels): ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.
    distortions : ndarray, shape (4,) or (5,)
        OpenCV distortion ``(k1, k2, p1, p2[, k3])``.
    rotation : ndarray, shape (3,)
        Rodrigues vector of the world->camera rotation (radians).
    translation : ndarray, shape (3,)
        World->camera translation t (metres): ``x_cam = R @ x_world + t``.
    fisheye : bool
        Fisheye model flag (kept for Calib.toml round trips; rendering needs False).
    extra : dict
        Other keys found in the file (e.g. DLT coefficients), written back unchanged.
    table_key : str
        Name of the TOML table the camera was read from (defaults to ``name`` on writing).
    """

    name: str
    size: tuple[int, int]
    matrix: np.ndarray
    distortions: np.ndarray = field(default_factory=lambda: np.zeros(4))
    rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fisheye: bool = False
    extra: dict = field(default_factory=dict)
    table_key: str = ""

    # ------------------------------------------------------------------ geometry
    @property
    def R(self) -> np.ndarray:
        """World->camera rotation matrix, shape (3, 3)."""
        return cv2.Rodrigues(np.asarray(self.rotation, dtype=np.float64))[0]

    @property
    def center(self) -> np.ndarray:
        """Camera centre in the world frame (metres), shape (3,)."""
        return -self.R.T @ np.asarray(self.translation, dtype=np.float64)

    @property
    def fx(self) -> float:
        return float(self.matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.matrix[1, 1])

    @property
    def projection_matrix(self) -> np.ndarray:
        """P = K [R | t], shape (3, 4), undistorted pixels."""
        Rt = np.hstack([self.R, np.asarray(self.translation, float).reshape(3, 1)])
        return np.asarray(self.matrix, float) @ Rt

    def project(self, points: np.ndarray, distort: bool = True) -> np.ndarray:
        """Project world points to pixels with ``cv2.projectPoints``.

        Parameters
        ----------
        points : array_like, shape (N, 3)
            World points (metres).
        distort : bool
            Apply the lens distortion (False gives ideal pinhole pixels).

        Returns
        -------
        ndarray, shape (N, 2)
            Pixel coordinates (u right, v down, origin at the top-left pixel centre).
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 3)
        dist = np.asarray(self.distortions, float) if distort else np.zeros(4)
        uv, _ = cv2.projectPoints(
            pts,
            np.asarray(self.rotation, float),
            np.asarray(self.translation, float),
            np.asarray(self.matrix, float),
            dist,
        )
        return uv.reshape(-1, 2)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame depth z (metres) of world points, shape (N,)."""
        pts = np.asarray(points, float).reshape(-1, 3)
        return (pts @ self.R.T + np.asarray(self.translation, float))[:, 2]

    def scaled(self, factor: float) -> "Camera":
        """The same camera with its image resampled by ``factor`` (e.g. 0.25).

        Pixel centres are preserved: ``c' = (c + 0.5) * factor - 0.5``.
        """
        w, h = self.size
        nw, nh = max(1, round(w * factor)), max(1, round(h * factor))
        sx, sy = nw / w, nh / h
        K = np.array(self.matrix, dtype=np.float64)
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return replace(self, size=(nw, nh), matrix=K)

    @classmethod
    def look_at(
        cls,
        name: str,
        size: tuple[int, int],
        focal_px: float,
        position,
        target,
        up=(0.0, 0.0, 1.0),
    ) -> "Camera":
        """A distortion-free camera at ``position`` looking at ``target`` (world, metres).

        The principal point is the image centre; ``up`` fixes the roll (image v points
        along -up as far as possible).
        """
        c = np.asarray(position, float)
        z = np.asarray(target, float) - c
        z /= np.linalg.norm(z)
        upv = np.asarray(up, float)
        x = np.cross(z, upv)
        if np.linalg.norm(x) < 1e-9:  # looking along up: pick any roll
            x = np.cross(z, [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.vstack([x, y, z])
        w, h = size
        K = np.array([[focal_px, 0, (w - 1) / 2], [0, focal_px, (h - 1) / 2], [0, 0, 1.0]])
        return cls(
            name=name,
            size=(int(w), int(h)),
            matrix=K,
            rotation=cv2.Rodrigues(R)[0].ravel(),
            translation=-R @ c,
        )

    # ------------------------------------------------------------------ Mitsuba
    def crop_parameters(self, crop: tuple[int, int, int, int]) -> dict:
        """Mitsuba ``perspective`` parameters of the pixel window ``crop = (x, y, w, h)``.

        The window is rendered as a camera of its own: ``w`` x ``h`` pixels, the same focal
        length, the principal point moved by ``(-x, -y)``. Pixel ``(u, v)`` of the window is
        pixel ``(x + u, y + v)`` of the image.

        Returns
        -------
        dict
            ``size`` (w, h) and the sensor keys ``x_fov`` (deg),
            ``principal_point_offset_x`` and ``principal_point_offset_y`` (fractions of
            the window).
        """
        K = np.asarray(self.matrix, float)
        cx, cy, cw, ch = (int(v) for v in crop)
        return {
            "size": (cw, ch),
            "x_fov": math.degrees(2.0 * math.atan(cw / (2.0 * K[0, 0]))),
            "principal_point_offset_x": 0.5 - (K[0, 2] - cx + 0.5) / cw,
            "principal_point_offset_y": 0.5 - (K[1, 2] - cy + 0.5) / ch,
        }

    def render_problem(self) -> tuple[str, str] | None:
        """Why Mitsuba cannot render this camera, as ``(key, reason)``, or None.

        Its perspective sensor needs square pixels without skew and no fisheye lens.
        """
        K = np.asarray(self.matrix, float)
        if abs(K[0, 0] - K[1, 1]) > 1e-6 * K[0, 0] or abs(K[0, 1]) > 1e-9 * K[0, 0]:
            return ("matrix", f"Mitsuba needs square pixels without skew (fx={K[0, 0]:g}, fy={K[1, 1]:g}, "
                              f"skew={K[0, 1]:g}); resample the images")  # fmt: skip
        if self.fisheye:
            return ("fisheye", "fisheye cameras cannot be rendered")
        return None

    def mitsuba_sensor(
        self,
        spp: int = 4,
        crop: tuple[int, int, int, int] | None = None,
        sample_border: bool = True,
    ) -> dict:
        """Mitsuba ``perspective`` sensor dictionary for this camera.

        Parameters
        ----------
        spp : int
            Samples per pixel of the sensor's sampler.
        crop : (x, y, width, height), optional
            Render only this pixel window of the image: a film of the window's size, with
            the field of view and principal point of the window (see
            :meth:`crop_parameters`), not Mitsuba's film crop. The sensor's parameters are
            made opaque, so moving the window (:meth:`crop_parameters` through
            ``mi.traverse``) and other cameras with windows of the same size reuse the
            compiled kernels; only a new window size compiles.
        sample_border : bool
            Needed by projective integrators for gradients at the image border.

        Raises
        ------
        InputError
            For non-square pixels, skew or a fisheye camera, which Mitsuba cannot model.
        """
        import mitsuba as mi

        problem = self.render_problem()
        if problem:
            raise InputError(f"camera {self.name!r}: {problem[0]}: {problem[1]}")
        w, h = self.size
        world_to_cam = np.eye(4)
        world_to_cam[:3, :3] = self.R
        world_to_cam[:3, 3] = np.asarray(self.translation, float)
        to_world = np.linalg.inv(world_to_cam) @ np.diag([-1.0, -1.0, 1.0, 1.0])
        film = {
            "type": "hdrfilm",
            "width": int(w),
            "height": int(h),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
            "sample_border": bool(sample_border),
        }
        window = self.crop_parameters(crop or (0, 0, w, h))
        film.update(width=int(window["size"][0]), height=int(window["size"][1]))
        return {
            "type": "perspective",
            "to_world": mi.ScalarTransform4f(to_world.tolist()),
            "fov": window["x_fov"],
            "fov_axis": "x",
            "principal_point_offset_x": window["principal_point_offset_x"],
            "principal_point_offset_y": window["principal_point_offset_y"],
            "near_clip": 0.01,
            "far_clip": 1000.0,
            "film": film,
            "sampler": {"type": "independent", "sample_count": int(spp)},
        }

    # ------------------------------------------------------------------ file I/O
    def to_calib_table(self) -> dict:
        """This camera as a Pose2Sim/anipose ``Calib.toml`` table."""
        table = {
            "name": self.name,
            "size": [int(self.size[0]), int(self.size[1])],
            "matrix": np.asarray(self.matrix, float).tolist(),
            "distortions": np.asarray(self.distortions, float).tolist(),
            "rotation": np.asarray(self.rotation, float).ravel().tolist(),
            "translation": np.asarray(self.translation, float).ravel().tolist(),
            "fisheye": bool(self.fisheye),
        }
        table.update(self.extra)
        return table

    @classmethod
    def from_table(cls, t: Table, default_name: str = "") -> "Camera":
        """Read a camera from a Calib.toml-style table (keys as in :meth:`to_calib_table`).

        A ``rotation`` given as a 3x3 matrix is accepted and checked to be a rotation;
        ``rotation`` and ``translation`` given as 3x1 columns (``[[x], [y], [z]]``, as
        Pose2Sim's checkerboard calibration writes them) are read as the flat vectors.
        """
        known = ("name", "size", "matrix", "distortions", "rotation", "translation", "fisheye")
        name = t.str("name", default=default_name or None)
        size = t.vec("size", 2, positive=True)
        if any(int(v) != v for v in size):
            raise t.error("size", f"expected integer pixels, got {t.get('size')!r}")
        K = np.array(t.matrix("matrix", 3, 3))
        if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-9 or np.any(K[2, :2] != 0):
            raise t.error("matrix", f"not an intrinsic matrix: {K.tolist()}")
        dist = np.array(t.vec("distortions", default=(0, 0, 0, 0)))
        if len(dist) not in (4, 5, 8):
            raise t.error("distortions", f"expected 4, 5 or 8 numbers, got {len(dist)}")
        rot = t.get("rotation")
        if _is_column(rot):  # Pose2Sim's checkerboard calibration writes [[rx], [ry], [rz]]
            rvec = np.array(t.matrix("rotation", 3, 1)).ravel()
        elif isinstance(rot, list) and rot and isinstance(rot[0], list):
            R = np.array(t.matrix("rotation", 3, 3))
            check_rotation(R, t.file, t.field("rotation"))
            rvec = cv2.Rodrigues(R)[0].ravel()
        else:
            rvec = np.array(t.vec("rotation", 3))
        if _is_column(t.get("translation")):
            tvec = np.array(t.matrix("translation", 3, 1)).ravel()
        else:
            tvec = np.array(t.vec("translation", 3))
        fisheye = t.bool("fisheye", default=False)
        extra = {k: v for k, v in t.data.items() if k not in known}
        key = t.where.rsplit(".", 1)[-1] if t.where else ""
        return cls(name, (int(size[0]), int(size[1])), K, dist, rvec, tvec, fisheye, extra, key)


def _is_column(value) -> bool:
    """Whether a TOML value is written as a 3x1 column, ``[[x], [y], [z]]``."""
    return isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 1 for r in value)


def check_rotation(R: np.ndarray, file: str, field_name: str) -> None:
    """Raise :class:`InputError` unless ``R`` is a proper rotation matrix."""
    R = np.asarray(R, float)
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > ROTATION_TOLERANCE or np.linalg.det(R) < 0:
        raise InputError(
            f"{file}: {field_name}: not a rotation matrix (max |R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.6g})"
        )


def check_point_pairs(func: str, world, image) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their pixels (N, 2) as float arrays, checked for shape and finiteness.

    ``func`` names the calling function in the ``ValueError`` raised on a bad argument.
    """
    X = np.asarray(world, dtype=np.float64)
    x = np.asarray(image, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or x.shape != (len(X), 2):
        raise ValueError(f"calibration.{func}(): expected world (N, 3) and image (N, 2), got {X.shape} and {x.shape}")
    bad = np.flatnonzero(~(np.isfinite(X).all(1) & np.isfinite(x).all(1)))
    if bad.size:
        raise ValueError(f"calibration.{func}(): point {int(bad[0])} is not finite")
    return X, x
