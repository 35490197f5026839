"""The `timing` kind: Fig. 4 protocol: solution time against the number of samples."""

import dataclasses
from dataclasses import dataclass, field

from ...shared_settings import Protocol
from .. import Kind

MIN_BLOCKS = 6
CONDITION_LABELS = ("fig4", "points", "points, all threads", "points alone")
"""The conditions cell's rows: Fig. 4's problem (points and unit directions, one thread); the same number of
samples as points only, on one thread and on all the kernels' threads (the benchmarks' conditions,
`results/benchmarks.md`); and Fig. 4's points without its directions, on one thread."""
"""The fewest blocks whose median has a distribution-free 95% interval (`stats.median_interval`)."""


@dataclass(frozen=True)
class Timing:
    blocks: int = 9  # independent repeats per size, each the fastest of its calls; medians with 95% intervals
    calls: int = 5  # calls per block at least (of the estimator and, interleaved, of the reference A.T @ B)
    large_calls: int = 3  # calls per block at least for sizes of at least `large_from` samples
    block_seconds: float = 0.01  # more calls where they are fast: a block's fastest call outlasts short interference
    large_from: int = 100_000
    batch_elements: int = 300_000  # samples per batched call: batch size = min(max_batch, this // n, ...)
    max_batch: int = 1000
    batch_seconds: float = 0.02  # ... and at most the problems one call of the estimator takes this long for
    max_samples: dict[str, int] = field(default_factory=dict)  # estimator -> the largest size it is timed at
    conditions_of: str = "dq"  # timed at the largest size under the benchmarks' conditions too ("" for none)

    def problems(self) -> list[tuple[str, str]]:
        counts = {k: v for k, v in dataclasses.asdict(self).items() if isinstance(v, int)}
        problems = [(k, "a positive integer") for k, v in counts.items() if v < 1]
        problems += [(f"max_samples.{k}", "a positive integer") for k, v in self.max_samples.items() if v < 1]
        for key in ("block_seconds", "batch_seconds"):
            if not getattr(self, key) > 0:
                problems.append((key, "a positive number of seconds"))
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
            "clock",
        ),
        "blocks": ("estimator", "n_samples", "block", "single_s", "reference_s", "per_problem_batched_s"),
        "conditions": (
            "estimator",
            "n_samples",
            "condition",
            "n_points",
            "n_directions",
            "threads",
            "clock",
            "median_s",
            "low_s",
            "high_s",
            "blocks",
        ),
    },
    order=50,
    package=__name__,
)
