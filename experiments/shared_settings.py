"""Config sections that several experiment kinds share: the model scene, the true motion, the measurement noise."""

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class Scene:
    model: Literal["feeder"] = "feeder"
    features: Literal["points", "directions", "both"] = "points"
    # Where points come from: the model's vertices (the paper's protocol) or its surface.
    points_from: Literal["vertices", "surface"] = "vertices"


@dataclass(frozen=True)
class Motion:
    axis: tuple[float, float, float] = (3.0, 4.0, 6.0)
    angle_deg: float = 36.0
    translation: tuple[float, float, float] = (7.0, 8.0, 13.0)

    def problems(self) -> list[tuple[str, str]]:
        if all(a == 0 for a in self.axis):
            return [("axis", "a non-zero rotation axis")]
        return []


@dataclass(frozen=True)
class Noise:
    kind: Literal["gaussian"] = "gaussian"
    sigma: float = 0.5  # standard deviation of each measured coordinate

    def problems(self) -> list[tuple[str, str]]:
        return [("sigma", "a noise level >= 0")] if self.sigma < 0 else []


FEEDER_VERTICES = 32
"""The Feeder stand-in's vertex count (experiments/models/feeder.py; a test checks it)."""

ERROR_STATISTICS = (
    "trials",
    "failed",
    "failures",
    "median_rotation_deg",
    "p95_rotation_deg",
    "median_translation",
    "p95_translation",
)
"""The columns with which the accuracy tables summarise a set of trials (`trials.error_statistics`)."""


def sizes_problems(sizes: list[int]) -> list[tuple[str, str]]:
    return [("sizes", "a non-empty list of positive sizes")] if not sizes or any(n < 1 for n in sizes) else []


@dataclass(frozen=True)
class Protocol:
    """The model scene, the true motion, the measurement noise and the problem sizes: the paper's protocol, for
    the kinds that simulate it."""

    scene: Scene = field(default_factory=Scene)
    motion: Motion = field(default_factory=Motion)
    noise: Noise = field(default_factory=Noise)
    sizes: list[int] = field(default_factory=list)  # points (or samples) per problem

    def problems(self) -> list[tuple[str, str]]:
        out = sizes_problems(self.sizes)
        if self.scene.points_from == "vertices" and max(self.sizes, default=0) > FEEDER_VERTICES:
            out.append(("sizes", f"at most {FEEDER_VERTICES} points when drawing from the Feeder's vertices"))
        return out
