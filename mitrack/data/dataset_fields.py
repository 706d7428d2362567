"""Field checks of ``dataset.toml`` that :meth:`mitrack.data.dataset.Dataset.load` runs.

Each function validates one group of fields of the ``[dataset]`` (or ``[tracking]``) table
and raises :class:`~mitrack.io.toml.InputError` naming the file and the field; the order of
the checks is the order of the errors a user sees, so each function keeps its fields' order.
"""

from __future__ import annotations

from ..io.toml import Table

DEFAULT_PATTERN = "cam{camera}/{frame:04d}.png"


def read_cameras(d: Table, format_version: int) -> tuple[list[str], list[list[int]], str]:
    """The format version, camera names, image sizes and image pattern of ``[dataset]``.

    Parameters
    ----------
    d : Table
        The ``[dataset]`` table.
    format_version : int
        The newest format this mitrack reads; a newer ``format_version`` is an error.

    Returns
    -------
    cams : list of str
        Camera names, unique, in file order.
    sizes : list of [int, int]
        ``[width, height]`` (pixels) per camera; one size in the file applies to every camera.
    pattern : str
        The image path pattern with ``{camera}`` and ``{frame}`` fields.
    """
    version = d.int("format_version", format_version, minimum=1)
    if version > format_version:
        raise d.error("format_version", f"{version} is newer than this mitrack reads ({format_version})")
    cams = d.get("cameras")
    if not isinstance(cams, list) or not cams or not all(isinstance(c, str) for c in cams):
        raise d.error("cameras", f"expected a non-empty list of camera names, got {cams!r}")
    if len(set(cams)) != len(cams):
        raise d.error("cameras", f"duplicate camera names in {cams!r}")
    sizes = d.get("image_size")
    if isinstance(sizes, list) and sizes and not isinstance(sizes[0], list):
        sizes = [sizes] * len(cams)
    if (not isinstance(sizes, list) or len(sizes) != len(cams) or not all(
            isinstance(s, list) and len(s) == 2 and all(type(x) is int and x > 0 for x in s)
            for s in sizes)):  # fmt: skip
        raise d.error("image_size", "expected [width, height] or one per camera, "
                                    f"got {d.get('image_size')!r}")  # fmt: skip
    pattern = d.str("image_pattern", DEFAULT_PATTERN)
    try:
        pattern.format(camera=cams[0], frame=0)
    except (KeyError, IndexError, ValueError) as exc:
        raise d.error("image_pattern", f"{pattern!r}: only {{camera}} and {{frame}} "
                                       f"may appear ({exc})") from None  # fmt: skip
    return cams, sizes, pattern


def scene_camera_sizes(d: Table, spec, cams: list[str], sizes: list[list[int]]) -> list[tuple[int, int]]:
    """The scene cameras' ``(width, height)`` (pixels) for the dataset's cameras, in its order.

    Every camera must be in the scene ``spec`` (a :class:`~mitrack.render.scene.SceneSpec`),
    and its images a uniformly scaled copy of the scene camera's size (within 1 %).
    """
    camera_sizes = []
    scene_cams = [cam.name for cam in spec.cameras]
    for i, c in enumerate(cams):
        if c not in scene_cams:
            raise d.error("cameras", f"camera {c!r} is not in the scene {spec.path} "
                                     f"(its cameras: {', '.join(scene_cams)})")  # fmt: skip
        (W, H), (w, h) = spec.cameras[scene_cams.index(c)].size, sizes[i]
        if abs(w * H - h * W) > 0.01 * W * H:  # images may only be uniformly scaled
            raise d.error("image_size", f"camera {c!r}: {sizes[i]} is not a scaled copy of "
                                        f"the scene's {[W, H]} ({spec.path})")  # fmt: skip
        camera_sizes.append((W, H))
    return camera_sizes


def check_tracking_variables(tracking: Table, stage_variables) -> None:
    """``[tracking] variables``, when given, must list exactly the stages' variables (any order)."""
    if tracking.has("variables"):
        tv = tracking.get("variables")
        if not isinstance(tv, list) or set(tv) != set(stage_variables):
            raise tracking.error("variables", f"must list exactly the stages' variables "
                                              f"{list(stage_variables)}, got {tv!r}")  # fmt: skip


def read_flight(d: Table, first: int, n_frames: int) -> tuple[int, int] | None:
    """``[dataset] flight``: first and last airborne frame (inclusive) within the dataset's frames.

    None when the key is absent.
    """
    flight = None
    if d.has("flight"):
        fl = d.get("flight")
        last = first + n_frames - 1
        ints = isinstance(fl, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in fl)
        if not ints or len(fl) != 2 or not first <= fl[0] <= fl[1] <= last:
            raise d.error("flight", f"expected [first, last] frame numbers within {first}..{last}, got {fl!r}")
        flight = (fl[0], fl[1])
    return flight


def read_landmark_ref(d: Table, key: str) -> tuple[str, str | None, str | None] | None:
    """``[dataset] KEY``, ``KEY_map``, ``KEY_up``: a landmark file, its name map and up axis.

    Returns ``(file, map, up)`` as written (None when ``KEY`` is absent; a map or up axis
    without the file is an error).
    """
    if not d.has(key):
        for k in (f"{key}_map", f"{key}_up"):
            if d.has(k):
                raise d.error(k, f"needs {d.field(key)} (the landmark file it describes)")
        return None
    up = d.str(f"{key}_up", "") or None
    if up is not None and up not in ("y", "z"):
        raise d.error(f"{key}_up", f"{up!r} is not one of y, z")
    return d.str(key), d.str(f"{key}_map", "") or None, up


def landmark_file(d_file, ref: tuple[str, str | None, str | None]):
    """Read the landmark file of :func:`read_landmark_ref`, named as the body's points.

    ``d_file`` is the ``dataset.toml`` path: the file and a TOML map are relative to its folder.
    """
    from ..body.landmark_names import BUILTIN_MAPS, read_body_landmarks
    from ..io.toml import resolve_path

    path, mapping, up = ref
    if mapping is not None and mapping not in BUILTIN_MAPS:
        mapping = resolve_path(mapping, d_file)
    return read_body_landmarks(resolve_path(path, d_file), mapping, up)


def initial_pose_from_landmarks(d: Table, ref: tuple, body, frame: int) -> dict:
    """``[dataset] initial_pose_from``: the pose of ``frame`` by IK of the landmark file.

    Returns ``{variable: value}`` in metres and degrees (every variable of ``body``, the
    tracking body, :func:`mitrack.body.ik.solve_ik`).

    Raises
    ------
    InputError
        Naming the field and the file: no landmark frame ``frame``, or IK flags it.
    """
    from ..body.ik import solve_ik
    from ..io.toml import InputError, resolve_path

    try:
        lm = landmark_file(d.file, ref)
    except InputError as exc:
        raise d.error("initial_pose_from", str(exc)) from None
    path = resolve_path(ref[0], d.file)
    if frame not in [int(f) for f in lm.frames]:
        raise d.error("initial_pose_from", f"{path}: no frame {frame} (the dataset's first frame; "
                      f"its frames {int(lm.frames[0])}..{int(lm.frames[-1])})")  # fmt: skip
    r = solve_ik(body, lm, frames=[frame])
    if not r.ok[0]:
        raise d.error("initial_pose_from", f"{path}: frame {frame}: inverse kinematics failed: {r.reason[0]}")
    return {v.name: float(x) for v, x in zip(body.variables, body.variables.to_display(r.q[0]))}


def read_plates(d: Table, cams: list[str], sizes: list[list[int]]) -> dict:
    """``plates``: camera name -> background plate file (relative to the dataset folder), or
    a list of two (interlaced footage: the plates of the earlier and the later field, for
    frames ``2 t`` and ``2 t + 1``).

    Each camera must be one of ``cams`` and its plate a whole image of the camera's image
    size (``sizes``, ``[width, height]`` per camera).
    """
    from pathlib import Path

    from ..io.errors import InputError
    from ..io.images import check_image

    plates = d.get("plates", {})

    def files(v):
        return [v] if isinstance(v, str) else v if isinstance(v, list) and len(v) == 2 else None

    if not isinstance(plates, dict) or not all(
            files(v) is not None and all(isinstance(f, str) for f in files(v)) for v in plates.values()):  # fmt: skip
        raise d.error("plates", "expected a table of camera = image file (or [earlier field's, later field's]), "
                                f"got {plates!r}")  # fmt: skip
    root = Path(d.file).parent
    for cam, value in plates.items():
        if cam not in cams:
            raise d.error("plates", f"camera {cam!r} is not one of the dataset's cameras ({', '.join(cams)})")
        for rel in files(value):
            path = root / rel
            if not path.is_file():
                raise d.error(f"plates.{cam}", f"{path}: file does not exist")
            try:
                size = check_image(path)
            except InputError as exc:
                raise d.error(f"plates.{cam}", str(exc)) from None
            if list(size[:2]) != list(sizes[cams.index(cam)]):
                raise d.error(f"plates.{cam}", f"{path}: is {size[0]}x{size[1]}, the camera's images are "
                                               f"{sizes[cams.index(cam)][0]}x{sizes[cams.index(cam)][1]}")  # fmt: skip
    return dict(plates)


def read_shading_body(d: Table, file, body) -> str | None:
    """``shading_body`` as written (None: none), its file checked to exist and to pose like
    the tracking ``body`` (:func:`check_shading_body`)."""
    from ..body.model import load_body
    from ..io.toml import resolve_path

    ref = d.str("shading_body", "") or None
    if ref is not None:
        path = resolve_path(ref, file)
        if not path.is_file():
            raise d.error("shading_body", f"{path}: file does not exist")
        check_shading_body(load_body(path), body, d.loc("shading_body"))
    return ref


def check_shading_body(shading, body, where: str) -> None:
    """A shading body (loaded) must pose like the tracking ``body``: the same segments and
    variables, in the same order; else an error starting with ``where`` (file and field)."""
    from ..io.toml import InputError

    for what, a, b in (("segments", [g.name for g in shading.segments], [g.name for g in body.segments]),
                       ("variables", list(shading.variables.names), list(body.variables.names))):  # fmt: skip
        if a != b:
            raise InputError(f"{where}: {shading.path}: its {what} differ from the tracking body's ({body.path})")


def check_dataset_images(items, sizes) -> None:
    """Every image of ``items`` ``(frame, camera index, camera name, path)`` exists, is whole
    and RGB, and has its camera's size (``sizes``, ``(width, height)`` per camera index);
    :meth:`mitrack.data.dataset.Dataset.check_images`."""
    from ..io.errors import InputError
    from ..io.images import check_image

    for f, c, name, p in items:
        if not p.is_file():
            raise InputError(f"{p}: image missing (frame {f}, camera {name!r})")
        size = check_image(p)
        if tuple(size) != tuple(sizes[c]):
            raise InputError(f"{p}: image is {size[0]}x{size[1]}, dataset.toml says "
                             f"{sizes[c][0]}x{sizes[c][1]}")  # fmt: skip
