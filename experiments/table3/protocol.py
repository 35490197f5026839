"""The Table 3 protocol's parameters and config keys: point sets x noise draws per size, and how the estimates of
one size become one sd per parameter (docs/design.md, Sec. 15)."""

from dataclasses import dataclass
from typing import Literal

from ..shared_settings import Protocol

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
    """The config keys of an experiment on the Table 3 draws beside the common ones (monte-carlo's, and the base of
    historical-svd's, whose recorded configs carry the seed spread too)."""

    trials: Trials = Trials()
    aggregation: Aggregation = Aggregation()
    seed_spread: SeedSpread = SeedSpread()

    def problems(self) -> list[tuple[str, str]]:
        out = super().problems()
        if self.scene.features != "points":
            out.append(("scene", "features = 'points' (the Table 3 protocol uses points only)"))
        if self.trials.point_sets < 2:
            out.append(("trials", "at least 2 point sets (the intervals resample the sets)"))
        return out
