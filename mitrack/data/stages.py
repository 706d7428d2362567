"""The stage plan: which pose variables the hierarchical search adjusts, stage by stage.

A dataset's ``[[stage]]`` tables (``docs/formats.md``, *Datasets*) list the stages in order;
without them :meth:`StagePlan.default` adds the body's variables outward from the pelvis, as
the paper does (Yeadon, Trewartha & Knight 2004).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.toml import InputError, Table

#: Groups of body variables in the order a default stage plan adds them (paper: outward).
STAGE_GROUPS = ("pelvis", "trunk", "head", "arms", "legs")


@dataclass(frozen=True)
class Stage:
    """One stage of the hierarchical search.

    Attributes
    ----------
    name : str
    variables : tuple of str
        Pose variables adjusted in this stage. The model images of the stage show the
        segments these and all earlier stages' variables move, with their ancestors.
    """

    name: str
    variables: tuple


@dataclass(frozen=True)
class StagePlan:
    """The ordered stages of the search (``[[stage]]`` tables of a dataset).

    Attributes
    ----------
    stages : tuple of Stage
    """

    stages: tuple

    @property
    def variables(self) -> tuple:
        """All tracked variables, in order of first appearance."""
        return tuple(dict.fromkeys(v for s in self.stages for v in s.variables))

    def cumulative(self, k: int) -> tuple:
        """Variables of stages ``0..k`` (the segments drawn at stage ``k``)."""
        return tuple(dict.fromkeys(v for s in self.stages[: k + 1] for v in s.variables))

    def indices(self, body, k: int | None = None) -> np.ndarray:
        """Pose-vector positions of stage ``k``'s variables (all stages when None)."""
        names = self.variables if k is None else self.stages[k].variables
        return body.variables.indices(names, "StagePlan")

    @classmethod
    def from_tables(cls, tables: list[Table], body, where: Table | None = None) -> "StagePlan":
        """Parse ``[[stage]]`` tables, checking every variable against ``body``.

        Raises
        ------
        InputError
            Naming the file and ``stage[i].field``: unknown keys or variables, a variable
            in two stages, an empty stage, no stages. ``passes = 1``, which older datasets
            hold, is accepted; any other value is refused (a stage runs once).
        """
        if not tables:
            if where is not None:
                raise where.error("stage", "needs at least one [[stage]] table")
            raise InputError("StagePlan.from_tables(): needs at least one stage")
        stages, seen = [], {}
        for t in tables:
            t.check_keys(("name", "variables", "passes"), ("name", "variables"))
            names = t.get("variables")
            if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
                raise t.error("variables", f"expected a non-empty list of names, got {names!r}")
            for n in names:
                if n not in body.variables:
                    raise t.error("variables", f"unknown pose variable {n!r} of body {body.name!r}")
                if n in seen:
                    raise t.error("variables", f"{n!r} is already in stage {seen[n]!r}")
                seen[n] = t.str("name")
            if t.has("passes") and t.int("passes") != 1:
                raise t.error("passes", "is no longer supported: every stage runs once (remove the key)")
            stages.append(Stage(t.str("name"), tuple(names)))
        return cls(tuple(stages))

    @classmethod
    def default(cls, names, body) -> "StagePlan":
        """Stages by body region (pelvis 6 -> trunk -> head -> arms -> legs) for ``names``.

        The pelvis stage always holds all translation and orientation variables.
        """
        names = set(names)
        stages = []
        for group in STAGE_GROUPS:
            vs = [v.name for v in body.variables
                  if (v.name in names and v.group == group)
                  or (group == "pelvis" and v.kind != "joint")]  # fmt: skip
            if vs:
                stages.append(Stage(group, tuple(vs)))
        return cls(tuple(stages))

    def to_toml(self) -> list[dict]:
        return [{"name": s.name, "variables": list(s.variables)} for s in self.stages]
