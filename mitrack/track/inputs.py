"""Fingerprints of a run's inputs, so that ``--resume`` cannot mix two datasets.

A run records a content hash of every file it reads: the dataset file, its scene, body and
truth, and every image. ``--resume`` compares them in that order and refuses at the first
that changed, naming it: a dataset replaced at the same path (or one image re-rendered) would
otherwise continue a run whose first fields came from other images. The config and stage plan
are part of the run's snapshot and compared as values.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from ..io.toml import InputError

__all__ = ["fingerprint", "input_fingerprints", "first_change"]

CHUNK = 1 << 20  # bytes read at a time


def fingerprint(path: str | Path) -> str:
    """BLAKE2b-128 of a file's bytes, hex; a missing file is an :class:`InputError`."""
    h = hashlib.blake2b(digest_size=16)
    try:
        with open(path, "rb") as f:
            while block := f.read(CHUNK):
                h.update(block)
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return h.hexdigest()


def input_fingerprints(dataset) -> list[list[str]]:
    """``[role, path, hash]`` of every file a run of ``dataset`` reads, in a fixed order:
    ``dataset.toml``, scene, body, truth (if any), the landmark files of ``initial_pose_from``
    and ``landmarks`` (if any), then the images frame by frame, camera by
    camera. Paths are as found now (absolute); only the hashes are compared on resume."""
    from ..data.dataset import DATASET_FILE
    from ..io.toml import resolve_path

    files = [("dataset", dataset.root / DATASET_FILE), ("scene", dataset.scene_path), ("body", dataset.body_path)]
    if dataset.truth_file is not None:
        files.append(("truth", dataset.root / dataset.truth_file))
    for role in ("initial_pose_from", "landmarks"):  # landmark files (docs/formats.md), when named
        ref = getattr(dataset, role, None)
        if ref is not None:
            files.append((role, resolve_path(ref[0], dataset.root / DATASET_FILE)))
    for frame in dataset.frames:
        for cam in dataset.cameras:
            files.append(("image", dataset.image_path(int(frame), cam)))
    return [[role, str(Path(p).resolve()), fingerprint(p)] for role, p in files]


def first_change(recorded: list, current: list) -> str | None:
    """The first input that differs between two :func:`input_fingerprints` lists, as a
    phrase for a message (None if they agree)."""
    for k in range(max(len(recorded), len(current))):
        if k >= len(recorded):
            return f"{current[k][0]} {current[k][1]} was not an input of the run"
        if k >= len(current):
            return f"{recorded[k][0]} {recorded[k][1]} is no longer an input"
        (role, path, old), (_, now_path, new) = recorded[k], current[k]
        if old != new:
            same = path == now_path
            return f"{role} {now_path} changed" if same else f"{role} {now_path} differs from the run's {path}"
    return None
