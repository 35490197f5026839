"""The `timing` kind: Fig. 4 protocol: solution time against the number of samples."""

import dataclasses
from dataclasses import dataclass

from ...sections import Protocol
from .. import Kind


@dataclass(frozen=True)
class Timing:
    repeats: int = 25  # single calls timed per size; the median is reported
    large_repeats: int = 5  # repeats for sizes of at least `large_from` samples
    large_from: int = 100_000
    batch_elements: int = 300_000  # samples per batched call: batch size = min(max_batch, this // n)
    max_batch: int = 1000

    def problems(self) -> list[tuple[str, str]]:
        return [(k, "a positive integer") for k, v in dataclasses.asdict(self).items() if v < 1]


@dataclass(frozen=True)
class Settings(Protocol):
    """The config keys of a timing experiment beside the common ones."""

    timing: Timing = Timing()


KIND = Kind(
    name="timing",
    settings=Settings,
    tables={
        "timing": (
            "estimator",
            "n_samples",
            "n_points",
            "n_directions",
            "median_s",
            "per_problem_batched_s",
            "batch_size",
            "repeats",
        ),
    },
    draws_figure=True,
    package=__name__,
)
