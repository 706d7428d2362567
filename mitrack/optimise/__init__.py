"""Optimisers over pose vectors. Pure numpy and scipy: a function of the pose is all they
see, never Mitsuba, Dr.Jit or another mitrack layer.

Write ``from mitrack import optimise as opt`` and call ``opt.gradient_descent(...)``. The
modules, in the order a field uses them:

- :mod:`~mitrack.optimise.common`: the parameters every optimiser shares, :class:`OptimResult`,
  argument checks, the counted score at a common seed.
- :mod:`~mitrack.optimise.start`: a field's start estimate and per-field bounds.
- :mod:`~mitrack.optimise.search`: derivative-free searches (grid scans, the paper's downhill
  stepping).
- :mod:`~mitrack.optimise.finite_differences`: finite-difference gradients.
- :mod:`~mitrack.optimise.linesearch`: the monotone line search.
- :mod:`~mitrack.optimise.descent`: gradient descent with one direction rule per method.
- :mod:`~mitrack.optimise.subspace`: the Newton step in a few directions (the valley step).
- :mod:`~mitrack.optimise.refine`: per-variable quadratic refinement with standard errors.
"""

from .common import CountedScore, OptimResult, as_vector, check_arguments, start_point, with_values
from .descent import BFGS, METHODS, ConjugateGradient, DirectionRule, Steepest, gradient_descent
from .finite_differences import fd_gradient
from .linesearch import line_search, parabola_vertex
from .refine import RefineResult, quadratic_refine, score_noise
from .search import downhill_stepping, grid_scan
from .start import bound_around, extrapolate
from .subspace import subspace_newton

__all__ = [
    "BFGS",
    "METHODS",
    "ConjugateGradient",
    "CountedScore",
    "DirectionRule",
    "OptimResult",
    "RefineResult",
    "Steepest",
    "as_vector",
    "bound_around",
    "check_arguments",
    "downhill_stepping",
    "extrapolate",
    "fd_gradient",
    "gradient_descent",
    "grid_scan",
    "line_search",
    "parabola_vertex",
    "quadratic_refine",
    "score_noise",
    "start_point",
    "subspace_newton",
    "with_values",
]
