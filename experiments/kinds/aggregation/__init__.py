"""The `aggregation` kind: how likely the published Table 3 column is under each reading of its aggregation.

The paper says only that its standard deviations are computed from each point set's draws. Each hypothesis
(`montecarlo.statistics.AGGREGATIONS`) is applied to many replications of the whole protocol, and the published
column is placed in the distribution it gives.
"""

from dataclasses import dataclass, field
from typing import Literal

from ...sections import Protocol
from .. import Kind
from ..montecarlo import Aggregation, Trials

HYPOTHESES = ("single-set", "mean-of-set-sd", "pooled-sd", "rms-of-set-sd", "median-of-set-sd")


@dataclass(frozen=True)
class AggregationStudy:
    replications: int = 200  # whole protocol runs per N: p-values down to 1 / (replications + 1)
    estimator: str = "dq"  # any exact estimator: with points only they agree to rounding
    published_method: Literal["DQ", "SVD"] = "DQ"

    def problems(self) -> list[tuple[str, str]]:
        return [("replications", "at least 20 replications")] if self.replications < 20 else []


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of an aggregation experiment beside the common ones."""

    trials: Trials = field(default_factory=Trials)
    aggregation: Aggregation = field(default_factory=Aggregation)  # its ddof applies to every hypothesis
    aggregation_study: AggregationStudy = AggregationStudy()


KIND = Kind(
    name="aggregation",
    settings=Settings,
    tables={
        "aggregates": (
            "hypothesis",
            "n_points",
            "parameter",
            "published",
            "median",
            "low",
            "high",
            "p_value",
        ),
        "columns": (
            "hypothesis",
            "cells",
            "consistent_cells",
            "smallest_p",
            "column_distance",
            "column_p",
        ),
    },
    draws_figure=False,
    package=__name__,
)
