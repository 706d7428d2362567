"""Rendering: the Mitsuba backend, the studio scene with its posable body and spotlights,
the integrators, the baked indirect light, model images, masks, crops and the ellipsoid
rasteriser. :mod:`mitrack.render.backend` is the one place that picks LLVM and the variant."""
