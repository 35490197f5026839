"""The estimator registry: in-tree estimators register with a decorator, other packages through entry points.

Whatever is registered (a plain function, a class, a factory or an instance) is wrapped in an `Estimator`
(`estimators.estimator`), which holds the contract of docs/design.md, Sec. 7 for every estimator, built-in or plugin
(plugins: Sec. 9).
"""

import dataclasses
import difflib
import inspect
import warnings
from collections.abc import Callable
from importlib import metadata
from typing import Any

from .compiled import METHODS as COMPILED_METHODS
from .errors import PluginUnavailableError, UnknownEstimatorError
from .estimator import Estimator

ENTRY_POINT_GROUP = "rigidbench.estimators"
BUILT_IN_PACKAGE = __name__.rsplit(".", 1)[0]


def _own_version() -> str:
    try:
        return metadata.version("rigidbench")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "source"


class _Registry:
    def __init__(self) -> None:
        self._estimators: dict[str, Estimator] = {}
        self._entry_points_loaded = False
        self.unavailable: dict[str, str] = {}  # plugin name -> why its library is missing

    def add(self, estimator: Estimator) -> None:
        existing = self._estimators.get(estimator.name)
        if existing is not None:
            raise ValueError(
                f"two estimators claim the name {estimator.name!r}: {existing.origin} and {estimator.origin}"
            )
        self._estimators[estimator.name] = estimator

    def _load_entry_points(self) -> None:
        if self._entry_points_loaded:
            return
        self._entry_points_loaded = True
        for entry_point in metadata.entry_points(group=ENTRY_POINT_GROUP):
            origin = f"entry point {entry_point.name!r} = {entry_point.value}"
            package = version = ""
            if entry_point.dist is not None:
                package, version = entry_point.dist.name, entry_point.dist.version
                origin += f" (package {package})"
            existing = self._estimators.get(entry_point.name)
            if existing is not None:  # the first (a built-in, which registers on import) keeps its name
                warnings.warn(
                    f"rigidbench: skipping estimator plugin {origin}: the name {entry_point.name!r} is taken by "
                    f"{existing.origin}; rename the entry point in the plugin's pyproject.toml "
                    f'([project.entry-points."{ENTRY_POINT_GROUP}"])',
                    RuntimeWarning,
                    stacklevel=3,
                )
                continue
            try:
                target = entry_point.load()
                estimator = as_estimator(target, entry_point.name, origin=origin, package=package, version=version)
            except PluginUnavailableError as error:
                self.unavailable[entry_point.name] = str(error)
                continue
            except Exception as error:
                warnings.warn(
                    f"rigidbench: skipping estimator plugin {origin}: {type(error).__name__}: {error}",
                    RuntimeWarning,
                    stacklevel=3,
                )
                continue
            self.add(estimator)

    def names(self, historical: bool = False, entry_points: bool = True) -> list[str]:
        """The sorted names of the estimators that are (historical=True) or are not historical variants; with
        entry_points=False only those registered so far, without importing any plugin."""
        if entry_points:
            self._load_entry_points()
        return sorted(n for n, e in self._estimators.items() if e.historical == historical)

    def get(self, name: str) -> Estimator:
        if name not in self._estimators:  # plugins load when first needed: a built-in does not import open3d
            self._load_entry_points()
        try:
            return self._estimators[name]
        except KeyError:
            raise self._unknown(name) from None

    def _unknown(self, name: str) -> UnknownEstimatorError:
        """The error for a name nothing is registered as: the known names, and the closest one if any is close."""
        known, variants = self.names(), self.names(historical=True)
        close = difflib.get_close_matches(name, known + variants, n=1)
        suggestion = f" (did you mean {close[0]!r}?)" if close else ""
        historical = f" (historical variants: {', '.join(variants)})" if variants else ""
        return UnknownEstimatorError(
            f"no estimator named {name!r}{suggestion}; available: {', '.join(known)}{historical}"
        )


REGISTRY = _Registry()


def _is_factory(target: Callable[..., Any]) -> bool:
    """A callable with no required parameters builds an estimator; one with parameters is a solver."""
    if hasattr(target, "estimate"):
        return False
    try:
        parameters = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return False
    return not any(p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in parameters)


def _first_docstring_line(target: Any) -> str:
    doc = inspect.getdoc(target) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def as_estimator(
    target: Any, name: str, *, origin: str, package: str = "", version: str = "", **metadata_overrides: Any
) -> Estimator:
    """Wrap an estimator instance, a class or factory (called with no arguments) or a plain function.

    Metadata comes from keyword overrides first, then from attributes of the object (`summary`, `reference`,
    `supports_directions`, `supports_weights`, `joint_optimum`, `historical`, `takes`), then from defaults: the
    first line of the docstring as summary, points only, weights supported, not historical. `compiled=True`
    (built-ins only) gives the estimator the compiled kernel registered under its name in `compiled.METHODS`.
    """
    if isinstance(target, Estimator):
        return dataclasses.replace(target, name=name, origin=origin, package=package, version=version)
    if inspect.isclass(target) or (callable(target) and _is_factory(target)):
        target = target()
    if hasattr(target, "estimate"):
        solver, source = target.estimate, target
    elif callable(target):
        solver, source = target, target
    else:
        raise TypeError(f"{origin}: {target!r} is neither an estimator, a class, a factory nor a function")

    def attribute(key: str, default: Any) -> Any:
        return metadata_overrides.get(key, getattr(source, key, default))

    try:
        takes_on_degenerate = "on_degenerate" in inspect.signature(solver).parameters
    except (TypeError, ValueError):  # a builtin or extension callable without a signature
        takes_on_degenerate = False
    reference = attribute("reference", "")
    summary = attribute("summary", "") or _first_docstring_line(source)
    if not summary or not reference:
        raise TypeError(f"{origin}: an estimator needs a one-line summary and a reference (citation)")
    return Estimator(
        name=name,
        summary=summary,
        reference=reference,
        supports_directions=bool(attribute("supports_directions", False)),
        supports_weights=bool(attribute("supports_weights", True)),
        joint_optimum=bool(attribute("joint_optimum", True)),
        historical=bool(attribute("historical", False)),
        takes=attribute("takes", "arrays"),
        kernel=COMPILED_METHODS.index(name) if metadata_overrides.get("compiled") else -1,
        takes_on_degenerate=takes_on_degenerate,
        solver=solver,
        origin=origin,
        package=package,
        version=version,
    )


def register(name: str, **metadata_overrides: Any) -> Callable[[Any], Any]:
    """Decorator registering an in-tree estimator (a class or a plain function) under `name`.

    Keyword arguments set the metadata (`reference=`, `summary=`, `supports_directions=`, ...); the decorated
    object is returned unchanged.
    """

    def decorator(target: Any) -> Any:
        origin = f"{target.__module__}.{getattr(target, '__qualname__', name)}"
        built_in = target.__module__.startswith(f"{BUILT_IN_PACKAGE}.")
        package, version = ("rigidbench", _own_version()) if built_in else (target.__module__.split(".")[0], "")
        REGISTRY.add(as_estimator(target, name, origin=origin, package=package, version=version, **metadata_overrides))
        return target

    return decorator


def names() -> list[str]:
    """The sorted names of the registered estimators, without the historical variants (entry points load on first
    use): what "all estimators" means everywhere."""
    return REGISTRY.names()


def historical_names() -> list[str]:
    """The sorted names of the historical variants: deliberately defective estimators, registered so that a defect
    can be run by name (`get`), and left out of `names()` and every set built on it."""
    return REGISTRY.names(historical=True)


def unavailable() -> dict[str, str]:
    """Plugins skipped because their library is not installed, with the reason each gave."""
    REGISTRY.names()
    return dict(REGISTRY.unavailable)


def get(name: str) -> Estimator:
    """The estimator registered as `name`; an unknown name raises UnknownEstimatorError (a KeyError) listing the
    available ones and suggesting the closest."""
    return REGISTRY.get(name)


def builtin_names() -> list[str]:
    """The sorted names of the estimators this package registers itself (not its peers, plugins or historical
    variants)."""
    # The built-ins register when this package is imported, so no plugin (nor open3d) is loaded to list them.
    in_tree = REGISTRY.names(entry_points=False)
    return [n for n in in_tree if REGISTRY.get(n).origin.startswith(f"{BUILT_IN_PACKAGE}.")]


def bundled_names() -> list[str]:
    """The built-ins and the peers this package registers through its own entry points: what the committed
    experiments run and the suite's tests check, whatever plugins are installed beside."""
    return sorted(n for n in names() if REGISTRY.get(n).package == "rigidbench")
