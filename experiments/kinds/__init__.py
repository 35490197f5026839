"""The registry of experiment kinds: each kind is one package under experiments/kinds/.

A kind's package declares, in its `__init__`, a `KIND`: its typed config section (`settings`, the TOML keys beside
the common ones of every config), the tables it writes with their columns, and whether it draws a figure. Its
`run` module splits an experiment into independent cells, runs one cell and combines the cells into tables; its
`report` module draws the figure and writes the report section from the result files alone. The runner and the
report loop over configs and their kinds; nothing is keyed by a config's name, so a new config of an existing kind
is one TOML file, and a new kind is one package (registered in `KINDS` below) and one config.
"""

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class Kind:
    name: str  # the config's `kind`
    settings: type  # dataclass of the kind's own config keys, with defaults in code
    tables: dict[str, tuple[str, ...]]  # role -> columns of each table it writes
    draws_figure: bool
    package: str  # where `run` and `report` live

    def run_module(self) -> ModuleType:
        """cells(experiment, names) -> keys, in the order the tables list them; run_cell(experiment, names, key,
        data_dir) -> {role: list of rows}. Each cell draws from its own random stream (seeded by the config's seed
        and the cell's key), so no cell depends on another or on the order they run in. Imports what running
        needs."""
        return importlib.import_module(f"{self.package}.run")

    def report_module(self) -> ModuleType:
        """section(ctx, experiment) -> Markdown; figure(ctx, experiment) -> Figure | None; summary(ctx, experiment)
        -> rows of the report's "which estimator when" table. Reads result files only."""
        return importlib.import_module(f"{self.package}.report")


_PACKAGES = (
    "montecarlo", "readings", "sensitivity", "historical", "timing", "noise", "degenerate", "mixed", "registration",
)  # fmt: skip


def _load() -> dict[str, Kind]:
    kinds = {}
    for package in _PACKAGES:
        kind = importlib.import_module(f"{__name__}.{package}").KIND
        kinds[kind.name] = kind
    return kinds


KINDS: dict[str, Kind] = _load()
"""Kinds by name, in the order the report presents them."""
