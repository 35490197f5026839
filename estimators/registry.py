"""The estimator registry: in-tree estimators register with a decorator, other packages through entry points.

Whatever is registered (a plain function, a class, a factory or an instance) is wrapped in an `Estimator`,
whose `estimate` validates the inputs, rejects degenerate problems and then calls the solver, so the
contract of docs/design.md, Sec. 7 holds for every estimator, built-in or plugin (plugins: Sec. 9).
"""

import dataclasses
import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Literal

import numpy as np

from .conditioning import OnDegenerate, require_determined
from .errors import InvalidInputError, PluginUnavailableError
from .geometry import from_reference_frames
from .problem import Problem, validate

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
        on_degenerate: OnDegenerate = "raise",
    ) -> np.ndarray:
        """The 4x4 transform T (shape (..., 4, 4)) with measured ~ R model + t minimising the one cost E.

        Features that do not fix the transform raise DegenerateInputError; so do features that fix its rotation
        only to worse than `conditioning.MAX_IMPRECISION` rad, unless `on_degenerate="warn"`, which returns the
        estimate with an IllConditionedWarning stating the precision the data allow.
        """
        if on_degenerate not in ("raise", "warn"):
            raise InvalidInputError(f"on_degenerate must be 'raise' or 'warn'; got {on_degenerate!r}")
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
        require_determined(problem, on_degenerate)
        return self.solve(problem)

    def solve(self, problem: Problem) -> np.ndarray:
        """Call the solver on an already validated problem."""
        if self.takes == "moments":
            return self.solver(problem.moments)
        # Array solvers see the problem in the moments' frame: about a reference point of each cloud, scaled to
        # unit extent, weights at most 1 (see `Moments`); their answer is mapped back. So every plugin inherits
        # the built-ins' range of scales, and none sees a coordinate its squares could overflow.
        m = problem.moments
        unit = np.where(m.scale > 0, m.scale, 1.0)  # coincident points: nothing to scale
        scale = unit[..., None, None]
        b = problem.point_weights / problem.point_weights.max(axis=-1, keepdims=True)
        directions = {}
        if problem.has_directions:
            # Relative to points of weight b, directions weigh a / (b_max L^2), capped so that it stays finite.
            relative = m.direction_scale / np.maximum(m.point_share, 1e-300)
            directions = {
                "model_directions": problem.model_directions,
                "measured_directions": problem.measured_directions,
                "direction_weights": np.minimum(problem.direction_weights * relative[..., None], 1e300),
            }
        T = np.asarray(
            self.solver(
                (problem.model_points - m.model_origin[..., None, :]) / scale,
                (problem.measured_points - m.measured_origin[..., None, :]) / scale,
                point_weights=b,
                **directions,
            ),
            dtype=float,
        )
        return from_reference_frames(T, m.model_origin, m.measured_origin, unit)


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


BUILT_IN_PACKAGE = __name__.rsplit(".", 1)[0]


def builtin_names() -> list[str]:
    """The sorted names of the estimators this package registers itself (not its peers, not plugins)."""
    return sorted(n for n in names() if REGISTRY.get(n).origin.startswith(f"{BUILT_IN_PACKAGE}."))
