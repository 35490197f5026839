"""The experiment kinds and their contract: each kind is one package under experiments/kinds/, found by scanning.

A kind's package declares, in its `__init__`, a `KIND`: its typed config section (`settings`, the TOML keys beside
the common ones of every config), the tables it writes with their columns, and its place in the report (`order`).
Its `run` module (`RunModule`) splits an experiment into independent cells and runs one cell; its `report` module
(`ReportModule`) writes the report section and summary rows from the result files alone, and draws the figure when
it defines one (`FigureReportModule`). The runner and the report loop over configs and their kinds; nothing is
keyed by a config's name, so a new config of an existing kind is one TOML file, and a new kind is one folder here
and one config. `tests/test_kinds.py` checks every kind against this contract.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from ..experiment import Experiment

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..report_context import ReportContext

Rows = list[dict[str, Any]]
"""A table's rows as a cell returns them: column -> value."""


@runtime_checkable
class RunModule(Protocol):
    """A kind's `run` module: what the runner and every executor call (`runner.tables`, `executors.run_cell`)."""

    def cells(self, experiment: Experiment, names: list[str]) -> list[tuple]:
        """The keys of the experiment's cells, in the order the tables list them; each key is a tuple of scalars
        (it names the cell in the store and in messages)."""
        ...

    def run_cell(self, experiment: Experiment, names: list[str], key: tuple, data_dir: Path | None) -> dict[str, Rows]:
        """One cell's rows, by table role. Each cell draws from its own random stream (seeded by the config's seed
        and the cell's key), so no cell depends on another or on the order they run in."""
        ...


@runtime_checkable
class ReportModule(Protocol):
    """A kind's `report` module: reads result files only, and never imports its `run` module."""

    def section(self, ctx: ReportContext, experiment: Experiment) -> str:
        """The experiment's section of the report, in Markdown."""
        ...

    def summary(self, ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
        """Rows (situation, use, evidence) of the report's "which estimator when" table."""
        ...


@runtime_checkable
class FigureReportModule(ReportModule, Protocol):
    """The report module of a kind that draws a figure (into the file its config's `figure` names)."""

    def figure(self, ctx: ReportContext, experiment: Experiment) -> Figure: ...


@dataclass(frozen=True)
class Kind:
    name: str  # the config's `kind`
    settings: type  # dataclass of the kind's own config keys, with defaults in code
    tables: dict[str, tuple[str, ...]]  # role -> columns of each table it writes
    order: int  # where its experiments stand in the report: by this, then by name
    package: str  # where `run` and `report` live

    def run_module(self) -> RunModule:
        """Imports what running needs."""
        return importlib.import_module(f"{self.package}.run")  # type: ignore[return-value]

    def report_module(self) -> ReportModule:
        return importlib.import_module(f"{self.package}.report")  # type: ignore[return-value]

    @property
    def draws_figure(self) -> bool:
        """Whether its report module defines `figure`; asking imports the report module (never the run module)."""
        return isinstance(self.report_module(), FigureReportModule)

    def problems_of(self, experiment: Experiment) -> list[tuple[str, str]]:
        """What is wrong with an experiment of this kind beside its common keys (`Experiment.problems`): a figure
        it cannot draw, tables other than its own, columns its tables lack."""
        out = []
        if experiment.figure and not self.draws_figure:
            article = "an" if self.name[0] in "aeiou" else "a"
            out.append(("figure", f"no figure: {article} {self.name} experiment draws none (leave the key out)"))
        if set(experiment.outputs) != set(self.tables):
            roles = ", ".join(f"[outputs.{r}]" for r in self.tables)
            out.append(("outputs", f"exactly the tables {roles} for a {self.name} experiment"))
        for role, output in experiment.outputs.items():
            if unknown := sorted(output.columns_named() - set(self.tables.get(role, output.columns_named()))):
                out.append(
                    (
                        f"outputs.{role}",
                        f"columns of the {role} table ({', '.join(self.tables[role])}); "
                        f"no such column: {', '.join(unknown)}",
                    )
                )
        return out


def _discovered() -> dict[str, Kind]:
    """Every sub-package here that declares a `KIND`, by its order; found through the package's own path, so that
    an installed wheel finds its kinds as the checkout does."""
    found = []
    for module in pkgutil.iter_modules(__path__):
        if module.ispkg:
            kind = getattr(importlib.import_module(f"{__name__}.{module.name}"), "KIND", None)
            if isinstance(kind, Kind):
                found.append(kind)
    for what in ("name", "order"):
        values = [getattr(kind, what) for kind in found]
        if shared := sorted({str(v) for v in values if values.count(v) > 1}):
            raise ImportError(f"two kinds share the {what} {', '.join(shared)}: each kind needs its own")
    return {kind.name: kind for kind in sorted(found, key=lambda kind: kind.order)}


KINDS: dict[str, Kind] = _discovered()
"""Kinds by name, in the order the report presents them."""
