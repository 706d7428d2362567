"""mitrack: physically lit analysis-by-synthesis tracking of whole-body human movement.

Data flows one way: dataset -> scene -> render -> score -> optimise -> track -> report.
Importing mitrack has no side effects; :func:`mitrack.render.backend.init` chooses LLVM and the
Mitsuba variant and is called by every entry point before rendering.
"""

__version__ = "0.1.0"
