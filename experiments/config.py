"""Typed, validated experiment configs: defaults live in these dataclasses, TOML files override them.

`load(path)` rejects unknown keys, wrong types and impossible values with a `ConfigError` that names the
file, the key and what was expected. The effective config (defaults filled in) is saved with every result,
and its hash identifies the result's provenance.
"""

import dataclasses
import hashlib
import json
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .kinds import KINDS, Kind
from .paths import CONFIG_DIR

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


class ConfigError(ValueError):
    """A config file is malformed; the message names the file, the key and what was expected."""

    def __init__(self, file: Path | str, key: str, expected: str, got: Any = dataclasses.MISSING):
        got_text = "" if got is dataclasses.MISSING else f", got {got!r}"
        super().__init__(f"{file}: [{key}] expected {expected}{got_text}")

    @classmethod
    def unknown_key(cls, file: Path | str, key: str, known: list[str]) -> "ConfigError":
        error = cls(file, key, "")
        error.args = (f"{file}: [{key}] is not a known key; known keys here: {', '.join(known)}",)
        return error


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

    @property
    def kind_spec(self) -> Kind:
        return KINDS[self.kind]

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.schema_version != SCHEMA_VERSION:
            out.append(("schema_version", f"schema version {SCHEMA_VERSION}"))
        if self.seed < 0:
            out.append(("seed", "a non-negative integer seed"))
        if self.figure and not plain_file_name(self.figure, ".svg"):
            out.append(("figure", "a plain .svg file name (no folder, not hidden): it goes into the report folder"))
        if self.figure and not self.kind_spec.draws_figure:
            article = "an" if self.kind[0] in "aeiou" else "a"
            out.append(("figure", f"no figure: {article} {self.kind} experiment draws none (leave the key out)"))
        if isinstance(self.estimators, list):
            if not self.estimators:
                out.append(("estimators", 'at least one estimator name, or "all"'))
            elif duplicated := sorted({n for n in self.estimators if self.estimators.count(n) > 1}):
                out.append(("estimators", f"each estimator once; listed more than once: {', '.join(duplicated)}"))
        tables = self.kind_spec.tables
        if set(self.outputs) != set(tables):
            roles = ", ".join(f"[outputs.{r}]" for r in tables)
            out.append(("outputs", f"exactly the tables {roles} for a {self.kind} experiment"))
        for role, output in self.outputs.items():
            if unknown := sorted(output.columns_named() - set(tables.get(role, output.columns_named()))):
                out.append((f"outputs.{role}", f"columns of the {role} table ({', '.join(tables[role])}); "
                                               f"no such column: {', '.join(unknown)}"))  # fmt: skip
        files = [o.file for o in self.outputs.values()]
        if shared := sorted({f for f in files if files.count(f) > 1}):
            out.append(("outputs", f"one file per table; {', '.join(shared)} is named twice"))
        return out

    def output(self, file: str) -> Output:
        return next(o for o in self.outputs.values() if o.file == file)

    def as_dict(self) -> dict[str, Any]:
        """The effective config as a flat table, as in the TOML file: `build_experiment` reads it back."""
        common = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "settings"}
        return dataclasses.asdict(_Flat(**common)) | dataclasses.asdict(self.settings)  # type: ignore[arg-type]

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


_COMMON = [f.name for f in dataclasses.fields(Experiment) if f.name != "settings"]


def build_experiment(data: dict[str, Any], file: Path | str) -> Experiment:
    """An Experiment from a flat TOML table: the common keys, then the kind's own settings from the rest."""
    if "kind" not in data:
        raise ConfigError(file, "kind", f"a value (one of {', '.join(map(repr, KINDS))}); the key is required")
    if data["kind"] not in KINDS:
        raise ConfigError(file, "kind", "one of " + ", ".join(map(repr, KINDS)), data["kind"])
    data = _estimators_expanded(data, file)
    settings_type = KINDS[data["kind"]].settings
    own = {f.name for f in dataclasses.fields(settings_type)}
    for key in data:
        if key not in own and key not in _COMMON:
            raise ConfigError.unknown_key(file, key, sorted([*_COMMON, *own]))
    settings = build(settings_type, {k: v for k, v in data.items() if k in own}, file)
    return build(Experiment, {k: v for k, v in data.items() if k in _COMMON} | {"settings": settings}, file)


BUNDLED = "bundled"
"""`estimators = "bundled"`: the built-ins and the peers rigidbench ships (`distribution.bundled_estimators`), listed
by loading, so the effective config, its hash and the results are those of the explicit list."""


def _estimators_expanded(data: dict[str, Any], file: Path | str) -> dict[str, Any]:
    value = data.get("estimators")
    if value == BUNDLED:
        from .distribution import bundled_estimators

        return {**data, "estimators": bundled_estimators()}
    if isinstance(value, str) and value != "all":
        raise ConfigError(file, "estimators", f'a list of estimator names, "all" or "{BUNDLED}"', value)
    return data


def _describe(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if origin is Literal:
        return "one of " + ", ".join(repr(c) for c in typing.get_args(hint))
    if origin in (list, tuple):
        args = typing.get_args(hint)
        count = f"{len(args)} " if origin is tuple and Ellipsis not in args else ""
        return f"a list of {count}{_describe(args[0])} values"
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_describe(a) for a in typing.get_args(hint) if a is not type(None))
    if origin is dict:
        return "a table"
    if dataclasses.is_dataclass(hint):
        return "a table"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}.get(hint, str(hint))


def _coerce(hint: Any, value: Any, key: str, file: Path) -> Any:
    if hint is Any:  # already built (an experiment's settings)
        return value
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    fail = ConfigError(file, key, _describe(hint), value)
    if origin in (types.UnionType, typing.Union):
        for option in args:
            try:
                return _coerce(option, value, key, file)
            except ConfigError:
                continue
        raise fail
    if hint is type(None) and value is None:  # optional settings, as the provenance JSON stores them
        return None
    if origin is Literal:
        if value in args:
            return value
        raise fail
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise fail
        return build(hint, value, file, key)
    if origin is dict:
        if not isinstance(value, dict):
            raise fail
        return {k: _coerce(args[1], v, f"{key}.{k}", file) for k, v in value.items()}
    if origin in (list, tuple):
        if not isinstance(value, list):
            raise fail
        if origin is tuple and len(value) != len(args):
            raise fail
        item_hints = args if origin is tuple else [args[0]] * len(value)
        items = [_coerce(h, v, f"{key}[{i}]", file) for i, (h, v) in enumerate(zip(item_hints, value, strict=True))]
        return tuple(items) if origin is tuple else items
    if hint is float and isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):  # TOML has nan and inf; no setting of an experiment means either
            raise ConfigError(file, key, "a finite number", value)
        return float(value)
    if hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if hint in (bool, str) and isinstance(value, hint):
        return value
    raise fail


def build(cls: type, data: dict[str, Any], file: Path | str, where: str = "") -> Any:
    """Construct dataclass `cls` from a TOML table, checking keys, types and each section's `problems()`."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    prefix = f"{where}." if where else ""
    for key in data:
        if key not in fields:
            raise ConfigError.unknown_key(file, prefix + key, sorted(fields))
    values = {}
    for name, spec in fields.items():
        if name in data:
            values[name] = _coerce(hints[name], data[name], prefix + name, file)
        elif spec.default is dataclasses.MISSING and spec.default_factory is dataclasses.MISSING:
            raise ConfigError(file, prefix + name, f"a value ({_describe(hints[name])}); the key is required")
    obj = cls(**values)
    for key, expected in getattr(obj, "problems", list)():
        raise ConfigError(file, prefix + key, expected, getattr(obj, key, dataclasses.MISSING))
    return obj


def load(path: Path | str, overrides: dict[str, Any] | None = None) -> Experiment:
    """Read and validate one experiment config file, with `overrides` (a nested table, as in the TOML) merged
    over it before validation: how tests and sweeps shrink a config without editing its text."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(path, "", "an existing config file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(path, "", f"a readable config file ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(path, "", f"valid TOML ({error})") from None
    experiment = build_experiment(_merged(data, overrides or {}), path)
    if experiment.name != path.stem:
        raise ConfigError(path, "name", f"the file's own name {path.stem!r}", experiment.name)
    return experiment


def _merged(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    merged = dict(data)
    for key, value in overrides.items():
        both_tables = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = _merged(merged[key], value) if both_tables else value
    return merged


def all_configs(directory: Path = CONFIG_DIR) -> list[Experiment]:
    """Every experiment config in `directory`, sorted by name; a missing or empty folder is a ConfigError."""
    return [load(p) for p in config_paths(directory)]


def config_paths(directory: Path = CONFIG_DIR) -> list[Path]:
    """The config files in `directory`, sorted by name; a missing or empty folder is a ConfigError."""
    directory = Path(directory)
    paths = sorted(directory.glob("*.toml")) if directory.is_dir() else []
    if not paths:
        raise ConfigError(directory, "", "a folder holding experiment configs (*.toml)")
    return paths
