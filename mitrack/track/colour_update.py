"""The online update of the body's part colours from the tracked fields (``[track.colours]``).

The paper fixed each segment's colour before tracking and named updating it from the images
as future work. A garment's reflectance is known only roughly before a run: ``mitrack
colours`` samples it at the dataset's initial pose, which noisy landmarks put a few
centimetres off, so a part beside the performer's limb samples the room. With
``colours.update`` each field whose loss check does not call it lost is sampled at its
tracked pose (:func:`mitrack.score.photometric.sample_colours`: at ``render.scale``, the
dataset's shading body divided out, only the performer's pixels where a camera has a
background plate), and every part's colour for the next field is the median of the last
``colours.fields`` samples that saw it; a part none saw keeps the body file's colour.

The samples are kept in each field's result (``FieldResult.colours``), so a resumed run
takes up the colours it had. The last colours are written as a body file into the run
folder (:func:`write_colours`).

Off by default: a sample at a wrong pose teaches the model that pose's mix of garment and
room, which can hold a lost track lost; the loss check keeps lost fields out, not fields
off by less than its limit.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..render.renderer import Renderer
from ..render.scene import Scene
from ..score.photometric import sample_colours, write_body_colours
from ..score.plate import body_mask

__all__ = ["ColourUpdate", "COLOURS_FILE"]

#: Samples per pixel of the shading renders of a field's sample.
UPDATE_SPP = 32
#: Seed offset of those renders (added to the field's seed; other phases use others).
UPDATE_SEED = 61
#: Fewest pixels over all cameras for a part's sample in a field (else the part is unsampled there).
MIN_PIXELS = 30
#: The run folder's body file with the run's last colours.
COLOURS_FILE = "body-colours.toml"


class ColourUpdate:
    """Samples a tracked field's part colours and sets the tracker's body colours from the
    last fields' samples.

    Parameters
    ----------
    tracker : mitrack.track.tracker.Tracker
        Gives the dataset, the scene at ``render.scale``, the real plates and the settings.
    """

    def __init__(self, tracker):
        self.tracker = tracker
        self.settings = tracker.config.colours
        self._renderer = self._shader = None
        self.base: np.ndarray | None = None  # the body file's part colours, (n_parts, 3)
        #: the part colours now set (n_parts, 3); None: the body file's
        self.current: np.ndarray | None = None

    @property
    def enabled(self) -> bool:
        return bool(self.settings.update)

    def _setup(self):
        tr = self.tracker
        scene = tr.scene(tr.config.render.scale)
        if self._renderer is None:
            self._renderer = Renderer(scene)
            mesh = scene.measured_mesh
            self.base = np.asarray(mesh.colours, float)[mesh.part_first_vertex()]
            shading_body = tr.dataset.load_shading_body()
            if shading_body is not None:
                self._shader = Renderer(Scene(tr.spec, shading_body, scale=scene.scale))
        return scene

    def colours_for(self, previous: list) -> np.ndarray | None:
        """The part colours (n_parts, 3) for the field after the results ``previous``: per part
        the median of the last ``colours.fields`` samples that saw it, the body file's colour
        where none did; None where no earlier field was sampled."""
        samples = [r.colours for r in previous if r.colours is not None][-self.settings.fields :]
        if not samples:
            return None
        self._setup()
        stack = np.array([[[np.nan] * 3 if rgb is None else rgb for rgb in s] for s in samples], float)
        seen = np.isfinite(stack).all(-1)  # (samples, parts)
        out = self.base.copy()
        for p in np.flatnonzero(seen.any(0)):
            out[p] = np.median(stack[seen[:, p], p], axis=0)
        return np.clip(out, 0.0, 1.0)

    def apply(self, previous: list) -> None:
        """Set every scale's body to :meth:`colours_for` ``previous`` (nothing before the first
        sample)."""
        colours = self.colours_for(previous)
        if colours is None:
            return
        self.current = colours
        for scene in self.tracker.body_scenes():
            self.paint(scene)

    def paint(self, scene: Scene) -> None:
        """Give ``scene``'s body the current part colours (nothing before the first sample)."""
        if self.current is not None:
            scene.set_body_colours(self.current[scene.mesh.part])

    def sample(self, frame: int, q: np.ndarray, check: dict, seed: int, history: list) -> list | None:
        """The part colours of ``frame`` at its tracked pose ``q`` (m, rad), as lists (n_parts x
        3, None for a part seen by fewer than :data:`MIN_PIXELS` pixels), or None for a field
        the loss check calls lost. Appends a ``colours`` record to ``history``."""
        if check.get("lost"):
            history.append({"pass": 0, "stage": "colours", "phase": "colours", "sampled": 0,
                            "reason": "lost: not sampled"})  # fmt: skip
            self.tracker.log("  colours: the field is lost: not sampled")
            return None
        t0 = time.perf_counter()
        tr = self.tracker
        scene = self._setup()
        targets = [tr.dataset.target(frame, c, size=cam.size) for c, cam in enumerate(scene.cameras)]
        foreground = None
        if tr.dataset.plates:
            plates = tr.real_plates(frame, scene.scale)
            foreground = [[None if p is None else body_mask(t, p) for t, p in zip(targets, plates)]]
        s = sample_colours(self._renderer, [(q, targets)], spp=UPDATE_SPP, seed=seed + UPDATE_SEED,
                           shading_renderer=self._shader, foreground=foreground)  # fmt: skip
        seen = s.seen(MIN_PIXELS) & np.isfinite(s.reflectance).all(-1)
        history.append({"pass": 0, "stage": "colours", "phase": "colours", "sampled": int(seen.sum()),
                        "seconds": time.perf_counter() - t0})  # fmt: skip
        self.tracker.log(f"  colours: {int(seen.sum())} of {len(seen)} parts sampled")
        return [[float(x) for x in rgb] if ok else None for rgb, ok in zip(s.reflectance, seen)]

    def write_colours(self, out: Path, note: str) -> Path | None:
        """Write the dataset's body file with the current part colours to ``out`` /
        :data:`COLOURS_FILE` (nothing before the first sample); returns its path."""
        if self.current is None:
            return None
        return write_body_colours(self.tracker.dataset.body_path, self.current, Path(out) / COLOURS_FILE, note)
