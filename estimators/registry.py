"""The estimator registry: in-tree estimators register with a decorator, other packages through entry points.

Whatever is registered (a plain function, a class, a factory or an instance) is wrapped in an `Estimator`,
whose `estimate` validates the inputs, rejects degenerate problems and then calls the solver, so the
contract of docs/design.md, Sec. 7 holds for every estimator, built-in or plugin (plugins: Sec. 9).
"""

import dataclasses
import inspect
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Literal

import numpy as np

from . import backend
from .conditioning import OnDegenerate, check_determined, require_determined
from .errors import (
    DegenerateInputError,
    EstimatorContractError,
    EstimatorError,
    EstimatorShapeError,
    IllConditionedWarning,
    InvalidInputError,
    PluginUnavailableError,
)
from .geometry import from_reference_frames
from .problem import Problem, validate

ENTRY_POINT_GROUP = "rigidbench.estimators"
BUILT_IN_PACKAGE = __name__.rsplit(".", 1)[0]


def _own_version() -> str:
    try:
        return metadata.version("rigidbench")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "source"


@dataclass(frozen=True)
class Estimator:
    """A registered estimator: metadata plus a solver behind the one validated `estimate` signature.

    `supports_weights` is False for solvers that ignore weights (they then reject unequal weights), and
    `joint_optimum` is False for solvers that do not minimise the joint point-and-direction cost (the
    Faugeras-Hebert separate solve); the conformance kit reads both to decide which checks apply. `historical`
    marks a deliberately defective variant (`estimators.historical`): reachable by name through `get`, never
    part of `names()` or of any default set (docs/design.md, Sec. 9).
    """

    name: str
    summary: str
    reference: str
    supports_directions: bool
    solver: Callable[..., np.ndarray] = field(repr=False)
    takes: Literal["arrays", "moments"] = "arrays"
    supports_weights: bool = True
    joint_optimum: bool = True
    historical: bool = False
    origin: str = ""
    package: str = ""  # the distribution it comes from, and its version
    version: str = ""
    kernel: int = -1  # a built-in's index in backend.COMPILED_METHODS, -1 without a compiled path
    takes_on_degenerate: bool = False  # the solver has an `on_degenerate` keyword: it judges its own feature subset

    @property
    def label(self) -> str:
        """'estimator NAME (package PACKAGE VERSION)', for messages about its own failures."""
        source = f" (package {self.package} {self.version})".replace(" )", ")") if self.package else f" ({self.origin})"
        return f"estimator {self.name!r}{source}"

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
        kernels = backend.kernels_for(self.name) if self.kernel >= 0 else None
        path: backend.Path = "reference" if self.kernel >= 0 else "own"  # who answers if the kernel does not
        if kernels is not None:  # the compiled path (docs/design.md, Sec. 13), which may leave problems to numpy's
            T = kernels.estimate(self.kernel, model_points, measured_points, model_directions, measured_directions,
                                 point_weights, direction_weights)  # fmt: skip
            if T is not None:
                T = self._completed(kernels, T, on_degenerate)
                if T is not None:
                    return T
                kernels, path = None, "deferred"  # the kernel has seen these arrays and left them to the numpy path
        problem = self._validated(
            model_points,
            measured_points,
            model_directions=model_directions,
            measured_directions=measured_directions,
            point_weights=point_weights,
            direction_weights=direction_weights,
        )
        if kernels is not None:
            T = self._completed(kernels, kernels.estimate_problem(self.kernel, problem), on_degenerate)
            if T is not None:
                return T
            path = "deferred"
        require_determined(problem, on_degenerate)
        T = self.solve(problem, on_degenerate)
        backend.count(self.name, path, math.prod(problem.batch_shape))
        return T

    def _completed(self, kernels, outcome, on_degenerate: OnDegenerate) -> np.ndarray | None:
        """The compiled path's answer, with the numpy path's answers to any problems it left; None where the numpy
        path must answer the whole call: a single deferred problem, or deferred ones it would name by their index
        in the deferred problems alone (invalid input, a method's own refusal).

        The kernel answers only problems it vouches for, so the deferred ones hold every problem the numpy path
        would refuse or warn about: their conditioning, named and counted in the whole batch, says what the whole
        call would, and the problems the kernel answered keep the bits of their single calls (docs/design.md,
        Sec. 13)."""
        if isinstance(outcome, np.ndarray):
            backend.count(self.name, "compiled", math.prod(outcome.shape[:-2]))
            return outcome
        if outcome is kernels.DEFERRED:
            return None
        try:
            problem = self._validated(**outcome.arguments)
            warning = check_determined(problem, on_degenerate, within=(outcome.batch_shape, outcome.deferred))
        except InvalidInputError:  # from validation or the moments, which check the points for NaN
            return None
        try:
            answers = self.solve(problem)  # "raise": a method's own refusal or warning would name a deferred index
        except (InvalidInputError, DegenerateInputError):
            return None  # the numpy path refuses or warns for the whole batch
        if warning:
            warnings.warn(warning, IllConditionedWarning, stacklevel=3)
        backend.count(self.name, "compiled", math.prod(outcome.batch_shape) - len(outcome.deferred))
        backend.count(self.name, "deferred", len(outcome.deferred))
        return outcome.completed(answers)

    def _validated(self, model_points, measured_points, **features) -> Problem:
        return validate(
            model_points,
            measured_points,
            **features,
            supports_directions=self.supports_directions,
            supports_weights=self.supports_weights,
            estimator=f"estimator {self.name!r}",
        )

    def solve(self, problem: Problem, on_degenerate: OnDegenerate = "raise") -> np.ndarray:
        """Call the solver on an already validated problem (no uniqueness check), holding it to the output
        contract: an exception of its own is an EstimatorError naming it, a malformed answer an
        EstimatorContractError. A solver that takes `on_degenerate` gets it (docs/design.md, Sec. 9)."""
        policy = {"on_degenerate": on_degenerate} if self.takes_on_degenerate else {}
        if self.takes == "moments":
            return self._checked(self._call(problem.moments, **policy), problem.batch_shape)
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
        T = self._call(
            (problem.model_points - m.model_origin[..., None, :]) / scale,
            (problem.measured_points - m.measured_origin[..., None, :]) / scale,
            point_weights=b,
            **directions,
            **policy,
        )
        return from_reference_frames(self._checked(T, problem.batch_shape), m.model_origin, m.measured_origin, unit)

    def _call(self, *args, **kwargs) -> Any:
        try:
            return self.solver(*args, **kwargs)
        except (InvalidInputError, DegenerateInputError):
            raise  # the estimator's own refusal, in the contract's terms
        except Exception as error:
            raise EstimatorError(f"{self.label} failed: {type(error).__name__}: {error}") from error

    def _checked(self, T: Any, batch_shape: tuple[int, ...]) -> np.ndarray:
        """T as float64 if it keeps the output contract; EstimatorContractError saying how it does not."""
        try:
            T = np.asarray(T, dtype=float)
        except (TypeError, ValueError) as error:
            raise EstimatorShapeError(f"{self.label} returned {type(T).__name__}, not an array: {error}") from None
        expected = (*batch_shape, 4, 4)
        if T.shape != expected:
            raise EstimatorShapeError(
                f"{self.label} returned an array of shape {T.shape}; the contract is {expected}: one 4x4 transform "
                f"per problem of the batch"
            )
        problem = None
        if not np.isfinite(T).all():
            problem = "non-finite entries"
        elif (T[..., 3, :] != _BOTTOM_ROW).any():
            problem = "a bottom row other than (0, 0, 0, 1)"
        else:
            R = T[..., :3, :3]
            off = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
            if (off > ROTATION_TOLERANCE).any():
                problem = f"a rotation block that is not orthonormal (R^T R - I up to {off.max():.2g})"
            elif (np.linalg.det(R) < 0).any():
                problem = "a reflection (det R = -1) instead of a rotation"
        if problem:
            raise EstimatorContractError(f"{self.label} returned a transform with {problem}")
        return T


_BOTTOM_ROW = np.array([0.0, 0.0, 0.0, 1.0])
ROTATION_TOLERANCE = 1e-6
"""How far R^T R may be from the identity in a returned transform: single precision's rounding passes, a rotation
that is not one (scaled, sheared, unnormalised) does not."""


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

    def names(self, historical: bool = False) -> list[str]:
        """The sorted names of the estimators that are (historical=True) or are not historical variants."""
        self._load_entry_points()
        return sorted(n for n, e in self._estimators.items() if e.historical == historical)

    def get(self, name: str) -> Estimator:
        if name not in self._estimators:  # plugins load when first needed: a built-in does not import open3d
            self._load_entry_points()
        try:
            return self._estimators[name]
        except KeyError:
            variants = self.names(historical=True)
            historical = f" (historical variants: {', '.join(variants)})" if variants else ""
            raise KeyError(f"no estimator named {name!r}; available: {', '.join(self.names())}{historical}") from None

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


def as_estimator(
    target: Any, name: str, *, origin: str, package: str = "", version: str = "", **metadata_overrides: Any
) -> Estimator:
    """Wrap an estimator instance, a class or factory (called with no arguments) or a plain function.

    Metadata comes from keyword overrides first, then from attributes of the object (`summary`, `reference`,
    `supports_directions`, `supports_weights`, `joint_optimum`, `historical`, `takes`), then from defaults: the
    first line of the docstring as summary, points only, weights supported, not historical. `compiled=True`
    (built-ins only) gives the estimator the compiled kernel registered under its name in
    `backend.COMPILED_METHODS`.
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
        kernel=backend.COMPILED_METHODS.index(name) if metadata_overrides.get("compiled") else -1,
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
    """The estimator registered as `name`; an unknown name raises KeyError listing the available ones."""
    return REGISTRY.get(name)


def builtin_names() -> list[str]:
    """The sorted names of the estimators this package registers itself (not its peers, plugins or historical
    variants)."""
    return sorted(n for n in names() if REGISTRY.get(n).origin.startswith(f"{BUILT_IN_PACKAGE}."))


def bundled_names() -> list[str]:
    """The built-ins and the peers this package registers through its own entry points: what the committed
    experiments run and the suite's tests check, whatever plugins are installed beside."""
    return sorted(n for n in names() if REGISTRY.get(n).package == "rigidbench")
