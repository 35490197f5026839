"""The `mixed` kind: Points plus directions against points alone, over the direction weight."""

from dataclasses import dataclass, field

from ...first_order import MEDIAN_INTERVALS, PREDICTED_STATISTICS
from ...shared_settings import ERROR_STATISTICS, Protocol
from .. import Kind


@dataclass(frozen=True)
class MixedStudy:
    """Feeder vertices plus unit directions (face normals and edge directions), with direction noise."""

    direction_counts: list[int] = field(default_factory=lambda: [3, 6, 12])
    direction_sigma: float = 0.005  # per component of a unit direction, before renormalising
    direction_weights: list[float] = field(default_factory=lambda: [0.01, 0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5])
    trials: int = 200
    confidence: float = 0.95
    prediction_draws: int = 40_000  # Gaussian draws of the first-order prediction per cell (see noise_study)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if any(m < 1 for m in self.direction_counts):
            out.append(("direction_counts", "positive direction counts"))
        if self.direction_sigma < 0:
            out.append(("direction_sigma", "a noise level >= 0"))
        if any(w <= 0 for w in self.direction_weights):
            out.append(("direction_weights", "positive weights"))
        if self.trials < 2:
            out.append(("trials", "at least 2 trials"))
        if self.prediction_draws < 1:
            out.append(("prediction_draws", "at least one draw"))
        return out

    @staticmethod
    def likelihood_weight(point_sigma: float, direction_sigma: float) -> float:
        """a / b = sigma_p^2 / sigma_d^2: the weight that makes E the negative log-likelihood."""
        return point_sigma**2 / direction_sigma**2


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of a mixed experiment beside the common ones."""

    mixed_study: MixedStudy = MixedStudy()


KIND = Kind(
    name="mixed",
    settings=Settings,
    tables={
        "errors": (
            "n_points",
            "n_directions",
            "direction_weight",
            "estimator",
            "features",
            *ERROR_STATISTICS,
            *MEDIAN_INTERVALS,
            *PREDICTED_STATISTICS,
        ),
        "paired": (
            "n_points",
            "n_directions",
            "direction_weight",
            "comparison",
            "metric",
            "estimator",
            "other",
            "trials",
            "excluded",
            "same_to_rounding",
            "median_difference",
            "ci_low",
            "ci_high",
            "differs",
            "wilcoxon_p",
            "median",
            "other_median",
        ),
    },
    order=80,
    package=__name__,
)
