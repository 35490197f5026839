"""ICP front-ends: each turns two scans and a pose into correspondences that any registered estimator solves.

from experiments import frontends
result = frontends.align(source, target, estimator="dq", frontend="kdtree", init=T0)
result.transform, result.converged, result.history
"""

from collections.abc import Callable

import numpy as np

from .base import CorrespondenceError, Correspondences, Frontend
from .icp import AlignResult, Iteration, run_icp
from .kdtree import KDTreeFrontend


def _open3d(**options) -> Frontend:
    from .open3d_frontend import Open3DFrontend

    return Open3DFrontend(**options)


def _kiss_icp(**options) -> Frontend:
    from .kiss import KissICPFrontend

    return KissICPFrontend(**options)


FRONTENDS: dict[str, Callable[..., Frontend]] = {"kdtree": KDTreeFrontend, "open3d": _open3d, "kiss-icp": _kiss_icp}


def names() -> list[str]:
    """The registered front-ends."""
    return sorted(FRONTENDS)


def make(name: str, **options) -> Frontend:
    """A front-end by name, configured with its options; an unknown name lists the available ones."""
    try:
        factory = FRONTENDS[name]
    except KeyError:
        raise KeyError(f"no front-end named {name!r}; available: {', '.join(names())}") from None
    return factory(**options)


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
    happened: InvalidInputError for an empty or non-finite cloud, CorrespondenceError when no pairs, or too
    few, are found; never the identity in place of a pose.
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
