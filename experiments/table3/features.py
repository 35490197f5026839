"""Features of a published Table 3 column that its levels alone do not show: theta's fall from N = 10 to 30,
tested among replicated aggregates (docs/design.md, Sec. 15)."""

import numpy as np

from .protocol import PARAMETERS
from .statistics import CONFIDENCE

SCALING_SIZES = (10, 30)  # theta's fall from N = 10 to 30, a feature of the published column
ALPHA = 1 - CONFIDENCE


def theta_fall(aggregates: dict[int, np.ndarray], published: dict[int, float]) -> dict[str, float | bool]:
    """theta's ratio from N = 10 to 30 among replicated aggregates ((replications, 4) per N, independent between
    the sizes), with the published column's (its theta value per N): the ratio's median and central CONFIDENCE
    range and whether the published ratio is inside; NaN (and not reproduced) when a size is missing."""
    small, large = SCALING_SIZES
    if not {small, large} <= set(aggregates):
        nan = float("nan")
        return {"published": nan, "median": nan, "low": nan, "high": nan, "reproduced": False}
    theta = PARAMETERS.index("theta_deg")
    ratio = aggregates[small][:, theta] / aggregates[large][:, theta]
    observed = published[small] / published[large]
    low, median, high = np.quantile(ratio, [ALPHA / 2, 0.5, 1 - ALPHA / 2])
    reproduced = bool(low <= observed <= high)
    return {
        "published": float(observed),
        "median": float(median),
        "low": float(low),
        "high": float(high),
        "reproduced": reproduced,
    }
