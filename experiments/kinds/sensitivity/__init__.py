"""The `geometry-sensitivity` kind: how far the Feeder stand-in's geometry and origin move Table 3, and which
published features any geometry in the box reproduces.

Each variant (another origin, another order of the box's sides, random and alternative 32-vertex shapes in the
same box) gets the distribution of the Table 3 aggregate from the first-order model: every point set's predicted
standard deviations (`estimators.covariance`) times the chi distribution of a sample sd over the draws.
"""

from dataclasses import dataclass, field
from typing import Literal

from ...shared_settings import Protocol
from ...table3.protocol import Aggregation, Trials
from .. import Kind


@dataclass(frozen=True)
class SensitivityStudy:
    random_shapes: int = 20  # 32 points uniform in the box
    surface_shapes: int = 10  # 32 points uniform on the box's faces
    replications: int = 2000  # simulated protocol runs per variant and N
    published_method: Literal["DQ", "SVD"] = "DQ"

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.random_shapes < 0 or self.surface_shapes < 0:
            out.append(("random_shapes", "a number of shapes >= 0"))
        if self.replications < 100:
            out.append(("replications", "at least 100 replications (for 95% ranges)"))
        return out


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of a geometry-sensitivity experiment beside the common ones."""

    trials: Trials = field(default_factory=Trials)
    aggregation: Aggregation = field(default_factory=Aggregation)
    sensitivity: SensitivityStudy = field(default_factory=SensitivityStudy)


KIND = Kind(
    name="geometry-sensitivity",
    settings=Settings,
    tables={
        "levels": (
            "group",
            "variant",
            "n_points",
            "parameter",
            "expected",
            "low",
            "high",
            "published",
            "consistent",
        ),
        "features": (
            "group",
            "variant",
            "levels_reproduced",
            "cells",
            "theta_ratio",
            "theta_ratio_low",
            "theta_ratio_high",
            "published_theta_ratio",
            "scaling_reproduced",
            "orderings_reproduced",
            "sizes",
        ),
    },
    order=30,
    package=__name__,
)
