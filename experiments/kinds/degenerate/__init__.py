"""The `degenerate` kind: Outcomes at and near the degenerate limits."""

from dataclasses import dataclass, field
from typing import Literal

from .. import Kind


@dataclass(frozen=True)
class DegenerateStudy:
    """Point sets at and near the degenerate limits, with and without noise (noise as a fraction of size)."""

    cases: list[
        Literal["planar", "collinear", "nearly-collinear", "nearly-coincident", "cloudcompare-236", "cloudcompare-498"]
    ] = field(
        default_factory=lambda: [
            "planar",
            "collinear",
            "nearly-collinear",
            "nearly-coincident",
            "cloudcompare-236",
            "cloudcompare-498",
        ]
    )
    closeness: list[float] = field(default_factory=lambda: [1e-1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12])
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 1e-3])
    n_points: int = 10
    trials: int = 50
    correct_rotation_deg: float = 1e-4  # noise-free: correct when the rotation error is below this
    optimal_cost_rtol: float = 1e-6  # noisy: correct when the cost is this close to the best estimator's

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if any(not 0 < c < 1 for c in self.closeness):
            out.append(("closeness", "distances to the degenerate limit between 0 and 1"))
        if self.n_points < 4:
            out.append(("n_points", "at least 4 points"))
        if any(v < 0 for v in self.noise_levels):
            out.append(("noise_levels", "noise levels >= 0"))
        return out


@dataclass(frozen=True)
class Settings:
    """The config keys of a degenerate experiment beside the common ones."""

    degenerate_study: DegenerateStudy = DegenerateStudy()


KIND = Kind(
    name="degenerate",
    settings=Settings,
    tables={
        "outcomes": (
            "case",
            "closeness",
            "noise",
            "estimator",
            "mode",
            "regime",
            "trials",
            "correct",
            "optimal",
            "reflection",
            "wrong",
            "DegenerateInputError",
            "other error",
            "median_rotation_deg",
            "max_rotation_deg",
            "median_rms",
            "other_errors",
        ),
    },
    order=70,
    package=__name__,
)
