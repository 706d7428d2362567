"""The score: colour differences between model and target, a field's view (targets, windows,
crops, part silhouettes), and the objective with its Dr.Jit and finite-difference gradients."""
