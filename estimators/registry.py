"""The estimator registry: in-tree estimators register with a decorator, other packages through entry points.

Whatever is registered (a plain function, a class, a factory or an instance) is wrapped in an `Estimator`,
whose `estimate` validates the inputs, rejects degenerate problems and then calls the solver, so the
contract in DESIGN.md holds for every estimator, built-in or plugin.
"""

import dataclasses
import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Literal

import numpy as np

from .errors import PluginUnavailableError
from .problem import Problem, require_determined, validate

ENTRY_POINT_GROUP = "rigidbench.estimators"


@dataclass(frozen=True)
class Estimator:
    """A registered estimator: metadata plus a solver behind the one validated `estimate` signature.

    `supports_weights` is False for solvers that ignore weights (they then reject unequal weights), and
    `joint_optimum` is False for solvers that do not minimise the joint point-and-direction cost (the
    Faugeras-Hebert separate solve); the conformance kit reads both to decide which checks apply.
    """

    name: str
    summary: str
    reference: str
    supports_directions: bool
    solver: Callable[..., np.ndarray] = field(repr=False)
    takes: Literal["arrays", "moments"] = "arrays"
    supports_weights: bool = True
    joint_optimum: bool = True
    origin: str = ""

    def estimate(
        self,
        model_points,
        measured_points,
        *,
        model_directions=None,
        measured_directions=None,
        point_weights=None,
        direction_weights=None,
    ) -> np.ndarray:
        """The 4x4 transform T (shape (..., 4, 4)) with measured ~ R model + t minimising the one cost E."""
        problem = validate(
            model_points,
            measured_points,
            model_directions=model_directions,
            measured_directions=measured_directions,
            point_weights=point_weights,
            direction_weights=direction_weights,
            supports_directions=self.supports_directions,
            supports_weights=self.supports_weights,
            estimator=f"estimator {self.name!r}",
        )
        require_determined(problem)
        return self.solve(problem)

    def solve(self, problem: Problem) -> np.ndarray:
        """Call the solver on an already validated problem."""
        if self.takes == "moments":
            return self.solver(problem.moments)
        directions = (
            {
                "model_directions": problem.model_directions,
                "measured_directions": problem.measured_directions,
                "direction_weights": problem.direction_weights,
            }
            if problem.has_directions
            else {}
        )
        T = self.solver(
            problem.model_points, problem.measured_points, point_weights=problem.point_weights, **directions
        )
        return np.asarray(T, dtype=float)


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
            if entry_point.dist is not None:
                origin += f" (package {entry_point.dist.name})"
            try:
                target = entry_point.load()
                estimator = as_estimator(target, entry_point.name, origin=origin)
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

    def names(self) -> list[str]:
        self._load_entry_points()
        return sorted(self._estimators)

    def get(self, name: str) -> Estimator:
        self._load_entry_points()
        try:
            return self._estimators[name]
        except KeyError:
            raise KeyError(f"no estimator named {name!r}; available: {', '.join(sorted(self._estimators))}") from None

    def remove(self, name: str) -> None:
        del self._estimators[name]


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


def as_estimator(target: Any, name: str, *, origin: str, **metadata_overrides: Any) -> Estimator:
    """Wrap an estimator instance, a class or factory (called with no arguments) or a plain function.

    Metadata comes from keyword overrides first, then from attributes of the object (`summary`, `reference`,
    `supports_directions`, `supports_weights`, `joint_optimum`, `takes`), then from defaults: the first line
    of the docstring as summary, points only, weights supported.
    """
    if isinstance(target, Estimator):
        return dataclasses.replace(target, name=name, origin=origin)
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
        takes=attribute("takes", "arrays"),
        solver=solver,
        origin=origin,
    )


def register(name: str, **metadata_overrides: Any) -> Callable[[Any], Any]:
    """Decorator registering an in-tree estimator (a class or a plain function) under `name`.

    Keyword arguments set the metadata (`reference=`, `summary=`, `supports_directions=`, ...); the decorated
    object is returned unchanged.
    """

    def decorator(target: Any) -> Any:
        origin = f"{target.__module__}.{getattr(target, '__qualname__', name)}"
        REGISTRY.add(as_estimator(target, name, origin=origin, **metadata_overrides))
        return target

    return decorator


def names() -> list[str]:
    """The sorted names of all registered estimators (entry points load on first use)."""
    return REGISTRY.names()


def unavailable() -> dict[str, str]:
    """Plugins skipped because their library is not installed, with the reason each gave."""
    REGISTRY.names()
    return dict(REGISTRY.unavailable)


def get(name: str) -> Estimator:
    """The estimator registered as `name`; an unknown name raises KeyError listing the available ones."""
    return REGISTRY.get(name)
