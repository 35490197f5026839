"""The `timing` kind: Fig. 4 protocol: solution time against the number of samples."""

import dataclasses
from dataclasses import dataclass

from ...sections import Protocol
from .. import Kind

MIN_BLOCKS = 6
"""The fewest blocks whose median has a distribution-free 95% interval (`stats.median_interval`)."""


@dataclass(frozen=True)
class Timing:
    blocks: int = 9  # independent repeats per size, each the fastest of its calls; medians with 95% intervals
    calls: int = 5  # calls per block at least (of the estimator and, interleaved, of the reference A.T @ B)
    large_calls: int = 1  # calls per block at least for sizes of at least `large_from` samples
    block_seconds: float = 0.05  # more calls where they are fast: a block's fastest call outlasts short interference
    large_from: int = 100_000
    batch_elements: int = 300_000  # samples per batched call: batch size = min(max_batch, this // n)
    max_batch: int = 1000

    def problems(self) -> list[tuple[str, str]]:
        counts = {k: v for k, v in dataclasses.asdict(self).items() if isinstance(v, int)}
        problems = [(k, "a positive integer") for k, v in counts.items() if v < 1]
        if not self.block_seconds > 0:
            problems.append(("block_seconds", "a positive number of seconds"))
        if self.blocks < MIN_BLOCKS:
            problems.append(("blocks", f"at least {MIN_BLOCKS}, for a 95% interval on the median"))
        return problems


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
            "low_s",
            "high_s",
            "reference_s",
            "ratio",
            "ratio_low",
            "ratio_high",
            "per_problem_batched_s",
            "batched_low_s",
            "batched_high_s",
            "batch_size",
            "blocks",
        ),
        "blocks": ("estimator", "n_samples", "block", "single_s", "reference_s", "per_problem_batched_s"),
    },
    draws_figure=True,
    package=__name__,
)
