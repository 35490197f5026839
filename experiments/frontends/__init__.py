"""ICP front-ends: each turns two scans and a pose into correspondences that any registered estimator solves.

from rigidbench.experiments import frontends
result = frontends.align(source, target, estimator="dq", frontend="kdtree", init=T0)
result.transform, result.converged, result.history
"""

import inspect

import numpy as np

from .base import CorrespondenceError, Correspondences, Frontend
from .icp import AlignResult, Iteration, run_icp
from .kdtree import KDTreeFrontend
from .kiss import KissICPFrontend
from .open3d_frontend import Open3DFrontend

# Each class imports its library (open3d, kiss-icp) only when it is made.
FRONTENDS: dict[str, type] = {"kdtree": KDTreeFrontend, "open3d": Open3DFrontend, "kiss-icp": KissICPFrontend}


def names() -> list[str]:
    """The registered front-ends."""
    return sorted(FRONTENDS)


def make(name: str, **options) -> Frontend:
    """A front-end by name, configured with its options. An unknown name lists the available front-ends (KeyError),
    an unknown option the front-end's options (TypeError), and a bad value says what it must be (InvalidInputError)."""
    try:
        cls = FRONTENDS[name]
    except KeyError:
        raise KeyError(f"no front-end named {name!r}; available: {', '.join(names())}") from None
    known = list(inspect.signature(cls).parameters)
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise TypeError(
            f"front-end {name!r} has no option {', '.join(map(repr, unknown))}; its options: {', '.join(known)}"
        )
    return cls(**options)


def align(
    source: np.ndarray,
    target: np.ndarray,
    *,
    estimator: str = "dq",
    frontend: str = "kdtree",
    init: np.ndarray | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-5,
    **options,
) -> AlignResult:
    """Register `source` (N, 3) to `target` (M, 3): the returned transform maps source into target.

    `options` configure the front-end (see its class). An estimator that takes no weights or no directions
    runs without them, and `result.ignored` says so. Bad input raises a ValueError subclass that says what
    happened: InvalidInputError for an empty or non-finite cloud, an `init` that is not a rigid 4x4 transform, a
    bad `max_iterations`, `tolerance` or option value; CorrespondenceError when no pairs, or too few, are found;
    never the identity in place of a pose. An unknown option is a TypeError that lists the front-end's options.
    """
    return run_icp(
        source,
        target,
        make(frontend, **options),
        estimator=estimator,
        init=init,
        max_iterations=max_iterations,
        tolerance=tolerance,
    )


__all__ = ["AlignResult", "CorrespondenceError", "Correspondences", "Frontend", "Iteration", "align", "make", "names"]
