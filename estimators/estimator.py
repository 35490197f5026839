"""The `Estimator` wrapper: whatever is registered is called through it, so the contract of docs/design.md, Sec. 7
holds for every estimator, built-in or plugin (plugins: Sec. 9). `estimate` validates the inputs, rejects
degenerate problems and then calls the solver (or a built-in's compiled kernel, Sec. 13), in the moments' frame, and
holds the answer to the output contract.
"""

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from . import backend
from .compiled.outcome import Outcome, Status
from .conditioning import OnDegenerate, check_determined, require_determined
from .errors import (
    DegenerateInputError,
    EstimatorContractError,
    EstimatorError,
    EstimatorShapeError,
    IllConditionedWarning,
    InvalidInputError,
)
from .geometry import from_reference_frames
from .problem import Problem, validate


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
    kernel: int = -1  # a built-in's index in compiled.METHODS, -1 without a compiled path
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
        arrays = {
            "model_directions": model_directions,
            "measured_directions": measured_directions,
            "point_weights": point_weights,
            "direction_weights": direction_weights,
        }
        problem = None
        if kernels is not None:  # the compiled path (docs/design.md, Sec. 13), which may leave problems to numpy's
            outcome = kernels.estimate(
                self.kernel,
                model_points,
                measured_points,
                model_directions,
                measured_directions,
                point_weights,
                direction_weights,
            )
            if outcome.status is Status.NOT_TAKEN:  # not the lean case: validated, then to the kernel
                problem = self._validated(model_points, measured_points, **arrays)
                outcome = kernels.estimate_problem(self.kernel, problem)
            T = self._completed(outcome, on_degenerate)
            if T is not None:
                return T
            path = "deferred"  # the kernel has seen these arrays and left them to the numpy path
        if problem is None:
            problem = self._validated(model_points, measured_points, **arrays)
        require_determined(problem, on_degenerate)
        T = self.solve(problem, on_degenerate)
        backend.count(self.name, path, math.prod(problem.batch_shape))
        return T

    def _completed(self, outcome: Outcome, on_degenerate: OnDegenerate) -> np.ndarray | None:
        """The compiled path's answer, with the numpy path's answers to any problems it left; None where the numpy
        path must answer the whole call: a deferred problem or batch, or a batch whose deferred problems it would
        name by their index in the deferred problems alone (invalid input, a method's own refusal).

        The kernel answers only problems it vouches for, so the deferred ones hold every problem the numpy path
        would refuse or warn about: their conditioning, named and counted in the whole batch, says what the whole
        call would, and the problems the kernel answered keep the bits of their single calls (docs/design.md,
        Sec. 13)."""
        if outcome.status is Status.SOLVED:
            backend.count(self.name, "compiled", math.prod(outcome.T.shape[:-2]))
            return outcome.T
        if outcome.status is not Status.PARTIAL:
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
