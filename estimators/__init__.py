"""rigidbench estimators: a registry of closed-form 3-D rigid transform estimators.

    from rigidbench import estimators
    estimators.names()                       # ['arun-svd', 'dq', ...]
    T = estimators.get("dq").estimate(model_points, measured_points)

Every estimator returns the 4x4 transform T with measured ~ R model + t that minimises
E = sum a |R n0 - n|^2 + sum b |R p0 + t - p|^2, and raises InvalidInputError or DegenerateInputError
instead of returning a wrong answer.
"""

# The built-in estimators register themselves on import.
from . import arun_svd, dq, faugeras_hebert, historical, horn_orthonormal, horn_quaternion  # noqa: F401
from .errors import (
    DegenerateInputError,
    EstimatorContractError,
    EstimatorError,
    EstimatorShapeError,
    IllConditionedWarning,
    InvalidInputError,
    PluginUnavailableError,
    UnknownEstimatorError,
)
from .estimator import Estimator
from .moments import Moments
from .problem import Problem, validate
from .registry import ENTRY_POINT_GROUP, get, names, register, unavailable
from .uncertainty import covariance, pose_standard_deviations

__all__ = [
    "ENTRY_POINT_GROUP",
    "DegenerateInputError",
    "Estimator",
    "EstimatorContractError",
    "EstimatorError",
    "EstimatorShapeError",
    "IllConditionedWarning",
    "InvalidInputError",
    "Moments",
    "PluginUnavailableError",
    "Problem",
    "UnknownEstimatorError",
    "covariance",
    "get",
    "names",
    "pose_standard_deviations",
    "register",
    "unavailable",
    "validate",
]
