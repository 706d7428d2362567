"""A motion prior added to the image score: :class:`PosePrior`.

The image score does not see every combination of the body's variables: rotating an arm
about its long axis while the forearm turns the other way, or twisting the abdomen against
the thorax, changes the images by less than their noise. Left to the image score alone such
combinations wander from field to field, and the start estimates extrapolate the wander.
The prior asks for the smallest change that explains the images: a penalty on each tracked
variable's distance from a reference pose (the tracker's: the previous field's result),

    prior(q) = weight * sum_i log(1 + ((q[i] - ref[i]) / scale[i]) ** 2),

with ``scale`` the start estimate's largest change per field (8 deg, 0.1 m by default) and
``weight`` a fraction of the previous field's image score (the score's own size, so that the
prior means the same on every dataset). Near the reference it is quadratic: a variable the
images determine moves as before, its score's curvature exceeding the prior's many times
over. Far from it the penalty grows only logarithmically (a Cauchy penalty), so that a limb
that really moved far pays little more for 90 deg than for 30.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PosePrior"]


class PosePrior:
    """``weight * sum(log(1 + ((q[idx] - ref[idx]) / scale[idx]) ** 2))``.

    Parameters
    ----------
    ref : array_like, shape (n,)
        The reference pose (internal units: m, rad).
    idx : int array_like, shape (m,)
        The variables the prior holds.
    scale : array_like, shape (n,)
        Change of each variable that costs ``weight`` (its units, > 0).
    weight : float
        Score units (>= 0, finite).

    Raises
    ------
    ValueError
        Bad shapes, a non-positive scale or a weight that is negative or not finite.
    """

    def __init__(self, ref, idx, scale, weight: float):
        self.ref = np.array(ref, float).reshape(-1)
        self.idx = np.array(idx, int).reshape(-1)
        scale = np.broadcast_to(np.asarray(scale, float), self.ref.shape)
        if not np.all(np.isfinite(self.ref)):
            raise ValueError(f"PosePrior(): ref must be finite, got {self.ref.tolist()}")
        if self.idx.size and (self.idx.min() < 0 or self.idx.max() >= self.ref.size):
            raise ValueError(f"PosePrior(): idx {self.idx.tolist()} outside 0..{self.ref.size - 1}")
        if not np.all(scale[self.idx] > 0):
            raise ValueError(f"PosePrior(): scale must be > 0, got {scale[self.idx].tolist()}")
        if not (np.isfinite(weight) and weight >= 0):
            raise ValueError(f"PosePrior(): weight must be finite and >= 0, got {weight}")
        self.weight = float(weight)
        self._inv = np.zeros(self.ref.size)
        self._inv[self.idx] = 1.0 / scale[self.idx] ** 2

    def value(self, q) -> float:
        """The prior at pose ``q`` (shape (n,))."""
        d = np.asarray(q, float) - self.ref
        return self.weight * float(np.sum(np.log1p(self._inv * d * d)))

    def gradient(self, q, indices) -> np.ndarray:
        """d prior / d ``q[indices]`` (shape ``(len(indices),)``, per internal unit)."""
        i = np.asarray(indices, int)
        d = np.asarray(q, float)[i] - self.ref[i]
        u = self._inv[i] * d
        return 2.0 * self.weight * u / (1.0 + u * d)
