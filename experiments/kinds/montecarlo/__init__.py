"""The `monte-carlo` kind: the Table 3 protocol, point sets x noise draws per size, the sd of each parameter."""

from dataclasses import dataclass
from typing import Literal

from ...shared_settings import Protocol
from .. import Kind

PARAMETERS = ("x", "y", "z", "theta_deg")
"""The four estimated parameters of Table 3, in the order of every array and column."""


@dataclass(frozen=True)
class Trials:
    point_sets: int = 25
    noise_draws: int = 20

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.point_sets < 1:
            out.append(("point_sets", "at least 1 point set"))
        if self.noise_draws < 2:
            out.append(("noise_draws", "at least 2 noise draws (a standard deviation needs two)"))
        return out


@dataclass(frozen=True)
class Aggregation:
    # The standard deviation over the noise draws of one point set, then the mean over the point sets.
    method: Literal["mean-of-set-sd"] = "mean-of-set-sd"
    ddof: int = 1  # sample standard deviation
    pooled: bool = True  # also the standard deviation over all trials, as extra columns

    def problems(self) -> list[tuple[str, str]]:
        return [("ddof", "0 or 1")] if self.ddof not in (0, 1) else []


@dataclass(frozen=True)
class SeedSpread:
    # Every cell over independent replications of the whole protocol, beside the config seed's value.
    seeds: int = 100
    estimator: str = "dq"  # with points only every exact estimator gives the same estimates to rounding

    def problems(self) -> list[tuple[str, str]]:
        return [("seeds", "at least 40 (a central 95% range needs one beyond each end)")] if self.seeds < 40 else []


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of a monte-carlo experiment beside the common ones."""

    trials: Trials = Trials()
    aggregation: Aggregation = Aggregation()
    seed_spread: SeedSpread = SeedSpread()

    def problems(self) -> list[tuple[str, str]]:
        out = super().problems()
        if self.scene.features != "points":
            out.append(("scene", "features = 'points' (monte-carlo experiments use points only)"))
        if self.trials.point_sets < 2:
            out.append(("trials", "at least 2 point sets (the intervals resample the sets)"))
        return out


KIND = Kind(
    name="monte-carlo",
    settings=Settings,
    tables={
        "sd": (
            "estimator",
            "n_points",
            "sd_x",
            "sd_y",
            "sd_z",
            "sd_theta_deg",
            "pooled_sd_x",
            "pooled_sd_y",
            "pooled_sd_z",
            "pooled_sd_theta_deg",
            *(f"expected_sd_{p}" for p in PARAMETERS),
            *(f"sd_{p}_{end}" for p in PARAMETERS for end in ("low", "high")),
            *(f"predicted_sd_{p}" for p in PARAMETERS),
            *(f"first_order_{what}_{p}" for p in PARAMETERS for what in ("p", "low", "high")),
        ),
        "agreement": (
            "estimator",
            "n_points",
            "reference",
            "max_translation_difference",
            "max_rotation_difference_deg",
        ),
        "limits": (
            "method",
            "n_points",
            "parameter",
            "published",
            "limit",
            "expected_at_limit",
            "probability_at_most",
            "probability_holm",
        ),
        "seeds": ("n_points", "parameter", "estimator", "seeds", "value", "mean", "sd", "low", "high"),
    },
    order=10,
    package=__name__,
)
