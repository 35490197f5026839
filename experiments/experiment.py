"""The experiment record every kind reads: the keys every config has (`Experiment`), its result tables
(`Output`) and their tolerances (`Tolerance`). The kinds build on it; the loader that validates a TOML file against
its kind's settings (`config.py`) sits above the kinds, so no arrow runs back up (docs/design.md, Sec. 11).
"""

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

SCHEMA_VERSION = 1


def plain_file_name(name: str, suffix: str) -> bool:
    """True for a visible file name with `suffix` and no folder part, so that it stays inside the results folder."""
    return (
        name.endswith(suffix)
        and len(name) > len(suffix)
        and Path(name).name == name
        and not name.startswith(".")
        and "\\" not in name
        and "/" not in name
    )


@dataclass(frozen=True)
class Tolerance:
    """How far a regenerated numeric cell may drift: |a - e| <= absolute + relative |e| by default.

    Every column is of one of three classes, and each config says beside its tolerances which and why: exact
    (both zero: identifiers, counts no rounding can change), statistical (Monte Carlo quantities, stable to
    rounding: tight tolerances) and rounding-level (errors at the eps scale, agreement between estimators,
    answers on data that do not determine them). A rounding-level column is compared as an order of magnitude
    (`decades`: |log10(a / e)| at most this, or |a - e| <= absolute) or against a bound (`at_most`: both the
    committed and the regenerated value at most this), never value to value.
    """

    absolute: float = 0.0
    relative: float = 0.0
    # A loose column (wall-clock timings) is reported when it drifts but never fails the diff.
    loose: bool = False
    decades: float | None = None
    at_most: float | None = None

    def problems(self) -> list[tuple[str, str]]:
        if self.absolute < 0 or self.relative < 0:
            return [("absolute", "non-negative tolerances")]
        if self.decades is not None and (self.decades <= 0 or self.relative or self.at_most is not None):
            return [("decades", "a positive number of decades, with at most an absolute floor beside it")]
        if self.at_most is not None and (self.absolute or self.relative or self.loose):
            return [("at_most", "a bound alone: a rounding-level column is not also compared value to value")]
        return []

    def accepts(self, expected: float, actual: float) -> bool:
        if math.isnan(expected) or math.isnan(actual):
            return math.isnan(expected) and math.isnan(actual)
        if math.isinf(expected) or math.isinf(actual):
            return expected == actual  # an infinity matches only itself (inf - inf is NaN, never within a bound)
        if self.at_most is not None:
            return expected <= self.at_most and actual <= self.at_most
        if abs(actual - expected) <= self.absolute + self.relative * abs(expected):
            return True
        return (
            self.decades is not None
            and expected > 0
            and actual > 0
            and abs(math.log10(actual / expected)) <= self.decades
        )

    def describe(self) -> str:
        if self.at_most is not None:
            return f"at most {self.at_most:g}"
        if self.decades is not None:
            return f"{self.decades:g} decade(s) or abs {self.absolute:g}"
        return f"abs {self.absolute:g} + rel {self.relative:g}"


@dataclass(frozen=True)
class Output:
    """One result table: its file name in the results folder, its key columns and per-column tolerances.

    Where a table's rows differ in class (noise-free rows carry rounding-level errors where noisy rows carry
    statistical ones), the table names the column that says each row's regime (`regime_column`), and
    `regime_tolerance[regime][column]` overrides the column's tolerance in the rows of that regime.
    """

    file: str
    identifiers: list[str]
    tolerance: dict[str, Tolerance] = field(default_factory=dict)
    default_tolerance: Tolerance = Tolerance(absolute=1e-12, relative=1e-9)
    regime_column: str = ""
    regime_tolerance: dict[str, dict[str, Tolerance]] = field(default_factory=dict)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if not plain_file_name(self.file, ".csv"):
            out.append(("file", "a plain file name ending in .csv (no folder, not hidden): it is written inside --out"))
        if not self.identifiers:
            out.append(("identifiers", "at least one identifier column"))
        elif duplicated := sorted({c for c in self.identifiers if self.identifiers.count(c) > 1}):
            out.append(("identifiers", f"each column once; listed more than once: {', '.join(duplicated)}"))
        if self.regime_tolerance and not self.regime_column:
            out.append(("regime_column", "the column that names each row's regime, for [regime_tolerance]"))
        return out

    def tolerance_of(self, column: str, regime: str | None = None) -> Tolerance:
        if regime is not None and column in self.regime_tolerance.get(regime, {}):
            return self.regime_tolerance[regime][column]
        return self.tolerance.get(column, self.default_tolerance)

    def columns_named(self) -> set[str]:
        """Every column this output's settings refer to: they must exist in the table its kind writes."""
        named = {*self.identifiers, *self.tolerance, *(c for t in self.regime_tolerance.values() for c in t)}
        return named | ({self.regime_column} if self.regime_column else set())


@dataclass(frozen=True)
class Experiment:
    """One experiment: the keys every config has, and its kind's own `settings` (`kinds.Kind.settings`)."""

    name: str
    kind: str
    description: str
    outputs: dict[str, Output]  # keyed by the table's role in its kind (`kinds.Kind.tables`)
    settings: Any
    schema_version: int = SCHEMA_VERSION
    seed: int = 0
    estimators: list[str] | Literal["all"] = "all"
    figure: str = ""  # file name of the figure in the report folder, if the kind draws one

    def problems(self) -> list[tuple[str, str]]:
        """What is wrong with the common keys; what its kind asks of it is `kinds.Kind.problems_of`."""
        out = []
        if self.schema_version != SCHEMA_VERSION:
            out.append(("schema_version", f"schema version {SCHEMA_VERSION}"))
        if self.seed < 0:
            out.append(("seed", "a non-negative integer seed"))
        if self.figure and not plain_file_name(self.figure, ".svg"):
            out.append(("figure", "a plain .svg file name (no folder, not hidden): it goes into the report folder"))
        if isinstance(self.estimators, list):
            if not self.estimators:
                out.append(("estimators", 'at least one estimator name, or "all"'))
            elif duplicated := sorted({n for n in self.estimators if self.estimators.count(n) > 1}):
                out.append(("estimators", f"each estimator once; listed more than once: {', '.join(duplicated)}"))
        files = [o.file for o in self.outputs.values()]
        if shared := sorted({f for f in files if files.count(f) > 1}):
            out.append(("outputs", f"one file per table; {', '.join(shared)} is named twice"))
        return out

    def output(self, file: str) -> Output:
        return next(o for o in self.outputs.values() if o.file == file)

    def as_dict(self) -> dict[str, Any]:
        """The effective config as a flat table, as in the TOML file: `build_experiment` reads it back."""
        common = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "settings"}
        # A section the experiment does not read is None in its settings (a registration on scans has no motion):
        # the effective config leaves it out.
        own = {k: v for k, v in dataclasses.asdict(self.settings).items() if v is not None}
        return dataclasses.asdict(_Flat(**common)) | own  # type: ignore[arg-type]

    @property
    def digest(self) -> str:
        """sha256 of the effective config: equal digests mean equal experiments. Only this kind's settings count."""
        canonical = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


@dataclass(frozen=True)
class _Flat:
    """Experiment's common keys, for `as_dict` (dataclasses.asdict recurses into the outputs)."""

    name: str
    kind: str
    description: str
    outputs: dict[str, Output]
    schema_version: int
    seed: int
    estimators: list[str] | str
    figure: str
