"""The `noise-sweep` kind: Error against noise for every estimator, with paired comparisons."""

from dataclasses import dataclass, field
from typing import Literal

from ...first_order import MEDIAN_INTERVALS, PREDICTED_STATISTICS
from ...shared_settings import ERROR_STATISTICS, sizes_problems
from .. import Kind


@dataclass(frozen=True)
class NoiseStudy:
    """Isotropic and anisotropic Gaussian noise, as a fraction of the object's size, over scenes and sizes."""

    levels: list[float] = field(default_factory=lambda: [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1])
    scenes: list[Literal["random-box", "feeder"]] = field(default_factory=lambda: ["random-box", "feeder"])
    noise_kinds: list[Literal["isotropic", "anisotropic"]] = field(default_factory=lambda: ["isotropic", "anisotropic"])
    anisotropy: tuple[float, float, float] = (0.5, 1.0, 3.0)  # per-axis multipliers of sigma (measured frame)
    trials: int = 200  # problems per cell, fewer for large N (points_budget)
    points_budget: int = 400_000  # trials x N at most this per cell
    reference: str = "arun-svd"  # the estimator the paired comparisons are against
    confidence: float = 0.95
    # Two estimators are equivalent in a cell when the whole confidence interval of their paired difference
    # lies within this fraction of the reference's median error.
    equivalence_margin: float = 1e-3
    # Gaussian draws of the first-order prediction per cell, pooled over its trials: the predicted median's Monte
    # Carlo error is under 1% at 40,000, against a measured median's interval of about +-8% at 200 trials.
    prediction_draws: int = 40_000

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if not self.levels or any(v < 0 for v in self.levels):
            out.append(("levels", "a non-empty list of noise levels >= 0"))
        if min(self.anisotropy) <= 0:
            out.append(("anisotropy", "positive multipliers"))
        if self.trials < 2:
            out.append(("trials", "at least 2 trials (paired statistics need two)"))
        if not 0 < self.confidence < 1:
            out.append(("confidence", "a confidence level between 0 and 1"))
        if self.prediction_draws < 1:
            out.append(("prediction_draws", "at least one draw"))
        return out


@dataclass(frozen=True)
class Settings:
    """The config keys of a noise-sweep experiment beside the common ones."""

    sizes: list[int] = field(default_factory=list)  # points per problem
    noise_study: NoiseStudy = NoiseStudy()

    def problems(self) -> list[tuple[str, str]]:
        return sizes_problems(self.sizes)


KIND = Kind(
    name="noise-sweep",
    settings=Settings,
    tables={
        "errors": (
            "scene",
            "noise_kind",
            "n_points",
            "noise",
            "estimator",
            *ERROR_STATISTICS,
            *MEDIAN_INTERVALS,
            *PREDICTED_STATISTICS,
        ),
        "paired": (
            "scene",
            "noise_kind",
            "n_points",
            "noise",
            "estimator",
            "reference",
            "trials",
            "same_to_rounding",
            "median_rotation_difference_deg",
            "ci_low_deg",
            "ci_high_deg",
            "differs",
            "equivalent",
            "max_estimate_difference_deg",
        ),
    },
    order=60,
    package=__name__,
)
