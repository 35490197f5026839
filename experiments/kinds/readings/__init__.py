"""The `readings` kind: Table 3 under every reading of what the paper leaves unstated, crossed.

The paper says that each point set's twenty draws give the standard deviations, and no more: not how the 25 sets'
values become one, not where the model's origin is (which moves every translation sd), not whether a set's points
may repeat. Each reading is one choice of all three: an aggregation, an origin and a sampling. For each, the
distribution of every Table 3 cell over replications of the whole protocol comes from the first-order model of
the estimates (docs/design.md, Sec. 15), checked against full Monte Carlo replications with real estimates; the
published columns are placed in those distributions, cell by cell and as a whole.
"""

from dataclasses import dataclass, field

from ...shared_settings import Protocol
from ...table3.protocol import Trials
from .. import Kind

AGGREGATIONS = ("mean_sd_ddof1", "mean_sd_ddof0", "median_sd", "single_set", "pooled", "rms_sd")
"""How a size's sets x draws estimates become one sd per parameter; `mean_sd_ddof1` is the suite's Table 3."""
ORIGINS = (
    "corner",
    "centroid",
    "box_centre",
    "corner_x",
    "corner_y",
    "corner_z",
    "corner_xy",
    "corner_xz",
    "corner_yz",
    "corner_xyz",
)
"""Where the model's origin is: the stand-in's lowest box corner (the suite's Table 3), the vertices' centroid, the
box centre, and the box's other seven corners (`corner_xz`: at the box's largest x and z, lowest y)."""
SAMPLINGS = ("without", "with")
"""How a set's points are drawn from the vertices: without replacement (the suite's Table 3) or with it."""
STATED = ("mean_sd_ddof1", "corner", "without")
"""The reading the suite's Table 3 (`table3`) uses."""
METHODS = ("SVD", "DQ")  # the paper's order


@dataclass(frozen=True)
class ReadingsStudy:
    replications: int = 10_000  # first-order replications of the protocol per sampling and N
    exact_replications: int = 200  # full Monte Carlo replications (real estimates) that check the first-order model
    estimator: str = "dq"  # the exact estimator of the check; with points only every exact one agrees to rounding

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.replications < 1000:
            out.append(("replications", "at least 1000 replications (for stable 95% ranges)"))
        if self.exact_replications < 20:
            out.append(("exact_replications", "at least 20 exact replications"))
        return out


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of a readings experiment beside the common ones."""

    trials: Trials = field(default_factory=Trials)
    readings: ReadingsStudy = field(default_factory=ReadingsStudy)

    def problems(self) -> list[tuple[str, str]]:
        out = super().problems()
        if self.scene.features != "points" or self.scene.points_from != "vertices":
            out.append(("scene", "features = 'points' from the vertices (the Table 3 protocol)"))
        return out


READING = ("aggregation", "origin", "sampling")

KIND = Kind(
    name="readings",
    settings=Settings,
    tables={
        "cells": (
            *READING,
            "N",
            "parameter",
            "method",
            "published",
            "median",
            "low",
            "high",
            "range_relative_se",
            "p_value",
            "reproduced",
        ),
        "columns": (
            *READING,
            "method",
            "cells",
            "reproduced_cells",
            "column_distance",
            "column_p",
            "theta_ratio_published",
            "theta_ratio_median",
            "theta_ratio_low",
            "theta_ratio_high",
            "theta_ratio_reproduced",
            "sigma_best",
            "sigma_low",
            "sigma_high",
            "sigma_best_p",
        ),
        "limits": (
            "aggregation",
            "methods",
            "N",
            "parameter",
            "published",
            "limit",
            "probability_at_most",
            "probability_holm",
        ),
        "check": (
            *READING,
            "N",
            "parameter",
            "exact_median",
            "model_median",
            "median_ratio",
            "exact_in_range",
            "ks_p",
        ),
    },
    order=20,
    package=__name__,
)
