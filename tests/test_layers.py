"""The import rules of the layers (docs/architecture.md), checked on the source with ``ast``.

Data flows one way, io -> body -> calibration -> render -> score -> optimise -> data -> track
-> report -> commands/cli, and a module may import only the layers listed for its own in
:data:`ALLOWED` (its own layer always, and the root package ``mitrack`` for ``__version__``).
Every import counts: absolute and relative, at module level and inside functions. Besides:

* ``optimise`` sees a function of the pose and nothing else: no mitrack module, and never
  Mitsuba or Dr.Jit;
* nothing outside ``experimental`` imports ``experimental``;
* ``data`` needs body (variables, kinematics, meshes), render (the scene with its cameras,
  and the renderer for synthesis), io (files and the colour transfer curves, which live
  low because both synthesis and the score use them) and calibration (the import of footage
  reads camera files and removes lens distortion); it does not need the score;
* ``report`` compares tracked runs with the truth: track, data, body, io.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mitrack"

#: Layer -> the other layers its modules may import.
ALLOWED = {
    "io": set(),
    "body": {"io"},
    "calibration": {"io"},
    "render": {"body", "calibration", "io"},
    "score": {"render", "body", "calibration", "io"},
    "optimise": set(),
    "data": {"body", "render", "calibration", "io"},
    "track": {"io", "body", "calibration", "render", "score", "optimise", "data"},
    "report": {"track", "data", "body", "io"},
    "experimental": {"io", "body", "calibration", "render", "score", "optimise", "data", "track", "report"},
    "commands": {"io", "body", "calibration", "render", "score", "optimise", "data", "track", "report"},
}  # fmt: skip
#: Third-party modules a layer may never import (top-level names).
FORBIDDEN_EXTERNAL = {"optimise": {"mitsuba", "drjit"}}


def layer_of(module: str) -> str | None:
    """The layer of a dotted module name: ``mitrack.render.scene`` -> ``render``.

    ``mitrack.cli`` and ``mitrack.__main__`` (``python -m mitrack``) belong to ``commands``;
    the root package ``mitrack`` to no layer (None).
    """
    parts = module.split(".")
    if parts[0] != "mitrack" or len(parts) == 1:
        return None
    return "commands" if parts[1] in ("cli", "__main__") else parts[1]


def imported_modules(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, dotted name)`` of everything ``source`` imports, relative imports resolved.

    ``module`` is the dotted name of the module the source belongs to (``is_package`` for an
    ``__init__.py``). ``from X import name`` yields ``X.name`` too, since ``name`` may be a
    submodule (``from ..calibration import files``).
    """
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((node.lineno, target))
            out += [(node.lineno, f"{target}.{alias.name}") for alias in node.names if alias.name != "*"]
    return out


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The import-rule violations of one module's source, one line each (empty when clean).

    One entry per import statement and layer it reaches against the rules, naming the first
    module of that statement that does.
    """
    own = layer_of(module)
    found: dict[tuple[int, str], str] = {}
    for line, name in imported_modules(source, module, is_package):
        top = name.split(".")[0]
        if top in FORBIDDEN_EXTERNAL.get(own, ()):
            found.setdefault((line, top), f"{module}:{line}: {own} imports {top} ({name})")
            continue
        other = layer_of(name) if top == "mitrack" else None
        if other is None or other == own or other not in ALLOWED:
            continue  # outside mitrack, the own layer, or a name from the root package (__version__)
        if (other == "experimental" and own != "experimental") or (own is not None and other not in ALLOWED[own]):
            found.setdefault((line, other), f"{module}:{line}: {own} imports {other} ({name})")
    return [found[k] for k in sorted(found)]


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        yield path, ".".join(parts), is_package


def test_every_module_keeps_to_its_layer():
    found, layers = [], set()
    for path, module, is_package in _modules():
        layers.add(layer_of(module))
        found += violations(path.read_text(), module, is_package)
    assert not found, "imports against the layers (docs/architecture.md):\n" + "\n".join(found)
    assert layers - {None} == set(ALLOWED), "a subpackage without a rule in ALLOWED, or a rule without one"


# ---------------------------------------------------------------------------- the checker itself
@pytest.mark.parametrize("source, module, expected", [
    ("from ..render import scene\n", "mitrack.body.model", ["mitrack.body.model:1: body imports render"]),
    ("import mitrack.score.objective\n", "mitrack.data.synth", ["mitrack.data.synth:1: data imports score"]),
    ("def f():\n    from ...score import objective\n", "mitrack.report.x.y",
     ["mitrack.report.x.y:2: report imports score"]),
    ("def f():\n    import drjit as dr\n", "mitrack.optimise.descent",
     ["mitrack.optimise.descent:2: optimise imports drjit"]),
    ("from mitsuba import load_dict\n", "mitrack.optimise.search",
     ["mitrack.optimise.search:1: optimise imports mitsuba"]),
    ("from ..io.toml import InputError\n", "mitrack.optimise.search",
     ["mitrack.optimise.search:1: optimise imports io"]),
    ("from .experimental import customise\n", "mitrack.cli", ["mitrack.cli:1: commands imports experimental"]),
    ("from ..experimental import customise\n", "mitrack.track.run",
     ["mitrack.track.run:1: track imports experimental"]),
    ("from .. import calibration\n", "mitrack.io.files", ["mitrack.io.files:1: io imports calibration"]),
    ("from . import camera\n", "mitrack.calibration", []),
    ("from ..io.toml import InputError\nimport numpy\n", "mitrack.body.model", []),
    ("from .. import __version__\n", "mitrack.data.synth", []),
    ("from ..track.run import Tracker\n", "mitrack.commands.track", []),
    ("from . import customise\n", "mitrack.experimental.fit_body_shape", []),
])  # fmt: skip
def test_checker_finds_a_violation(source, module, expected):
    is_package = module == "mitrack.calibration"
    got = [v.split(" (")[0] for v in violations(source, module, is_package)]
    assert got == expected


def test_checker_resolves_relative_imports():
    names = [n for _, n in imported_modules("from ..io import toml\nfrom . import x\n", "mitrack.body.model")]
    assert names == ["mitrack.io", "mitrack.io.toml", "mitrack.body", "mitrack.body.x"]
    names = [n for _, n in imported_modules("from .camera import Camera\n", "mitrack.calibration", True)]
    assert names == ["mitrack.calibration.camera", "mitrack.calibration.camera.Camera"]
