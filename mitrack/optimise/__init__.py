"""Optimisers over pose vectors: line search, gradient descent, per-variable quadratic
refinement, derivative-free searches and subspace Newton steps. Pure numpy and scipy: a
function of the pose is all they see, never Mitsuba."""
