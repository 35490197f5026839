"""Typed, validated experiment configs: defaults live in dataclasses (`experiment.py` and each kind's settings),
TOML files override them.

`load(path)` rejects unknown keys, wrong types and impossible values with a `ConfigError` that names the
file, the key and what was expected. The effective config (defaults filled in) is saved with every result,
and its hash identifies the result's provenance.
"""

import dataclasses
import difflib
import importlib
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal

from .experiment import Experiment, Output, Tolerance
from .kinds import KINDS
from .paths import CONFIG_DIR

__all__ = [
    "CONFIG_DIR",
    "ConfigError",
    "Experiment",
    "Output",
    "Tolerance",
    "all_configs",
    "build",
    "build_experiment",
    "config_paths",
    "load",
]
"""The loader, and the record it builds (`experiment.py`), for whoever reads configs."""


class ConfigError(ValueError):
    """A config file is malformed; the message names the file, the key (when it is about one) and what was
    expected, with the closest of `choices` to a misspelt name."""

    def __init__(
        self,
        file: Path | str,
        key: str,
        expected: str,
        got: Any = dataclasses.MISSING,
        choices: typing.Iterable[Any] = (),
    ):
        got_text = "" if got is dataclasses.MISSING else f", got {got!r}{_did_you_mean(got, choices)}"
        where = f"[{key}] " if key else ""
        super().__init__(f"{file}: {where}expected {expected}{got_text}")

    @classmethod
    def unknown_key(cls, file: Path | str, key: str, known: list[str]) -> "ConfigError":
        error = cls(file, key, "")
        hint = _did_you_mean(key.rpartition(".")[2], known)
        error.args = (f"{file}: [{key}] is not a known key{hint}; known keys here: {', '.join(known)}",)
        return error


def _did_you_mean(got: Any, choices: typing.Iterable[Any]) -> str:
    names = [c for c in choices if isinstance(c, str)]
    close = difflib.get_close_matches(got, names, n=1) if isinstance(got, str) else []
    return f" (did you mean {close[0]!r}?)" if close else ""


_COMMON = [f.name for f in dataclasses.fields(Experiment) if f.name != "settings"]


def build_experiment(data: dict[str, Any], file: Path | str) -> Experiment:
    """An Experiment from a flat TOML table: the common keys, then the kind's own settings from the rest."""
    if "kind" not in data:
        raise ConfigError(file, "kind", f"a value (one of {', '.join(map(repr, KINDS))}); the key is required")
    if data["kind"] not in KINDS:
        raise ConfigError(file, "kind", "one of " + ", ".join(map(repr, KINDS)), data["kind"], KINDS)
    upgraded = getattr(_kind_package(data["kind"]), "upgraded", None)  # reads records of older configs
    data = _estimators_expanded(upgraded(data) if upgraded else data, file)
    settings_type = KINDS[data["kind"]].settings
    own = {f.name for f in dataclasses.fields(settings_type)}
    for key in data:
        if key not in own and key not in _COMMON:
            raise ConfigError.unknown_key(file, key, sorted([*_COMMON, *own]))
    settings = build(settings_type, {k: v for k, v in data.items() if k in own}, file)
    experiment = build(Experiment, {k: v for k, v in data.items() if k in _COMMON} | {"settings": settings}, file)
    _refuse(experiment, KINDS[experiment.kind].problems_of(experiment), file)
    return experiment


def _kind_package(kind: str) -> types.ModuleType:
    """A kind's package, which may define `RETIRED` (config keys it no longer has: key -> what to write instead)
    and `upgraded(table)` (a provenance record's config of an older version, in today's keys)."""
    return importlib.import_module(KINDS[kind].package)


def _refuse_retired(data: dict[str, Any], file: Path) -> None:
    retired = getattr(_kind_package(data["kind"]), "RETIRED", {}) if data.get("kind") in KINDS else {}
    for key, instead in retired.items():
        section, _, name = key.rpartition(".")
        table = data.get(section, {}) if section else data
        if isinstance(table, dict) and name in table:
            raise ConfigError(file, key, "no such key any more: " + instead)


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
        raise ConfigError(file, key, _describe(hint), value, args)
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
    _refuse(obj, getattr(obj, "problems", list)(), file, prefix)
    return obj


def _refuse(obj: Any, problems: list[tuple[str, str]], file: Path | str, prefix: str = "") -> None:
    """A ConfigError for the first of `problems` (key, what was expected), if any."""
    for key, expected in problems:
        raise ConfigError(file, prefix + key, expected, getattr(obj, key, dataclasses.MISSING))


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
    data = {"name": path.stem} | _merged(data, overrides or {})  # the name defaults to the file's
    _refuse_retired(data, path)
    experiment = build_experiment(data, path)
    if experiment.name != path.stem:
        raise ConfigError(
            path, "name", f"the file's own name {path.stem!r} (or no name: it defaults to that)", experiment.name
        )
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
