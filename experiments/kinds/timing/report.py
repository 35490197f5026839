"""The report section and figure of a timing experiment (the paper's Fig. 4), from the result files.

Fig. 4 claims that DQ's solution time is linear in the number of samples. A straight line through times that a
fixed cost dominates says nothing about that, so each estimator is judged twice, on statistics that separate the
cases a referee would name:

- where the per-sample cost dominates (`PER_SAMPLE_SHARE`), by the log-log slope of time against samples with a
  bootstrap interval over the blocks: linear when the interval lies inside `LINEAR_BAND` around 1, which n log n,
  n^0.9 and n^1.1 over those sizes leave (the section computes their slopes and says so if one does not);
- over the paper's 3-30 samples, by the ratio of the 30-sample to the 3-sample time with its interval: flat (the
  fixed cost is most of a call) below `FLAT_RATIO`, growing above it, never "linear".

Each block is the fastest of several calls on the calling thread's CPU clock (`run.py`), and the verdicts read
each size's fastest block: interference (a busy neighbour's share of caches and memory, a preemption's refill) only
ever adds time, so slowed blocks, however many short of all, move no verdict. Categories are three-way (a verdict,
its opposite, not decided) on intervals with margins far from the data. `verdicts` collects every judgement the
section states; tests hold it fixed under preemption-like noise and flip it with data that really differ.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...markdown import table as markdown_table
from ...paper_values import PAPER_SECONDS_PER_SAMPLE, PAPER_TIMING_MACHINE
from ...report_context import ReportContext
from . import CONDITION_LABELS

PER_SAMPLE_SHARE = 0.9
"""The slope is taken over the sizes where the per-sample part of the affine fit over all sizes (time = fixed + per
sample x samples, weighted for relative error) is at least this share of the fitted call. A fixed cost of at most
1 - 0.9 of the smallest such call lowers a linear cost's slope by at most log10(1 / 0.9) = 0.046 divided by the
decades the sizes span: under 0.025 over two decades, half of `LINEAR_BAND`."""

LINEAR_BAND = 0.05
"""Linear means: the slope's 95% interval lies within 1 +- 0.05. The half-width has to sit between what a linear
cost shows and what the alternatives show over the same sizes. Over 10,000-1,000,000 samples n log n has the
log-log slope 1 + log10(ln 1e6 / ln 1e4) / 2 = 1.088 (1.079 over 100,000-1,000,000, 1.100 over 1,000-1,000,000),
n^0.9 and n^1.1 have 0.9 and 1.1; a linear cost with a fixed part shows 1 minus at most 0.023 there
(`PER_SAMPLE_SHARE`), and caches that change the per-sample cost by 10% over two decades move the slope by 0.02.
So the band tells n from n log n over any two of the decades here, by 0.03 at least; the section computes n log n's
slope for the sizes used and says when the band cannot. "Superlinear" or "sublinear" when the whole interval lies
beyond the band, "not decided" when it straddles an edge."""

PAPER_MAX_SAMPLES = 30
"""The paper's Fig. 4 spans 3 to about 30 samples."""

FIXED_MOST = 0.5
"""Over the paper's range a call is "flat" when the fixed cost is more than this share of a 30-sample call."""

FLAT_RATIO = 10 / (9 * FIXED_MOST + 1)
"""For time = fixed + per sample x n, t(30) / t(3) = 10 / (9 s + 1) with s the fixed cost's share of a 30-sample
call, so a ratio below 10 / 5.5 = 1.82 means s > 1/2. Flat when the ratio's whole interval is below, "grows" (the
per-sample cost is most of a 30-sample call) when it is above, not decided otherwise. A ratio below 1 (a 3-point
call slower than a mixed 30-sample one, as on a different code path) is flat too: the time does not grow."""

SPEED_MARGIN = 1.5
"""One estimator is called faster than another only when its interval lies more than this factor below the
other's: closer than that, a loaded machine or another CPU can swap them."""

LINEAR_PANEL_SPREAD = 10.0

BOOTSTRAP_REPLICATES = 1000
CONFIDENCE = 0.95

SlopeVerdict = Literal["linear", "superlinear", "sublinear", "not decided"]
RangeVerdict = Literal["flat", "grows", "not decided"]
NO_SLOPE = "not measured"
"""An estimator with fewer than two sizes where its per-sample cost dominates has no slope to judge."""


@dataclass(frozen=True)
class Interval:
    value: float
    low: float
    high: float

    def scaled(self, factor: float, digits: int = 1) -> str:
        value, low, high = (f"{x * factor:,.{digits}f}" for x in (self.value, self.low, self.high))
        return f"{value} ({low} to {high})"


def percentile_interval(value: float, spread: np.ndarray) -> Interval:
    tail = 100 * (1 - CONFIDENCE) / 2
    return Interval(value, *(float(q) for q in np.percentile(spread, [tail, 100 - tail])))


def _weighted_fits(samples: np.ndarray, seconds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fixed, per_sample) of each row of `seconds` (replicates x sizes), fitted for relative error: least squares
    of (fixed + per_sample n) / t - 1."""
    a, b = 1 / seconds, samples / seconds  # rows of the design matrix, per replicate
    aa, ab, bb = (a * a).sum(-1), (a * b).sum(-1), (b * b).sum(-1)
    ay, by = a.sum(-1), b.sum(-1)
    determinant = aa * bb - ab * ab
    return (bb * ay - ab * by) / determinant, (aa * by - ab * ay) / determinant


def affine_fit(samples: np.ndarray, seconds: np.ndarray) -> tuple[float, float]:
    """(fixed, per_sample) of seconds ~ fixed + per_sample * samples, weighted for relative error."""
    fixed, per_sample = _weighted_fits(np.asarray(samples, float), np.asarray(seconds, float)[None])
    return float(fixed[0]), float(per_sample[0])


def log_slopes(samples: np.ndarray, seconds: np.ndarray) -> np.ndarray:
    """The least-squares slope of log time against log samples, for each row of `seconds`."""
    x = np.log(np.asarray(samples, float))
    x = x - x.mean()
    y = np.log(np.asarray(seconds, float))
    return (y - y.mean(-1, keepdims=True)) @ x / (x @ x)


def model_slope(sizes: list[int], cost: Callable[[np.ndarray], np.ndarray]) -> float:
    """The log-log slope a cost law (n log n, n^0.9, ...) has over `sizes`, to set against a measured one."""
    samples = np.asarray(sizes, float)
    return float(log_slopes(samples, cost(samples)[None])[0])


ALTERNATIVES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "n log n": lambda n: n * np.log(n),
    "n^0.9": lambda n: n**0.9,
    "n^1.1": lambda n: n**1.1,
}


def per_sample_sizes(sizes: list[int], fixed: float, per_sample: float) -> list[int]:
    """The sizes where the fitted per-sample part is at least `PER_SAMPLE_SHARE` of the fitted call."""
    if per_sample <= 0:
        return []
    return [n for n in sizes if per_sample * n >= PER_SAMPLE_SHARE * (max(fixed, 0.0) + per_sample * n)]


@dataclass(frozen=True)
class Assessed:
    """One estimator's statistics, each with a bootstrap interval over its blocks (a fixed seed: the report is a
    function of the result files)."""

    fixed: float  # the affine fit over all its sizes, which chooses `sizes`
    per_sample_all: float
    sizes: list[int]  # where the per-sample cost dominates
    slope: Interval | None  # log-log, over `sizes`
    per_sample: Interval | None  # seconds per sample, the affine fit over `sizes`
    ratio: Interval | None  # t(last) / t(first) over the paper's range

    @property
    def slope_verdict(self) -> SlopeVerdict | str:
        if self.slope is None:
            return NO_SLOPE
        if self.slope.low >= 1 - LINEAR_BAND and self.slope.high <= 1 + LINEAR_BAND:
            return "linear"
        if self.slope.low > 1 + LINEAR_BAND:
            return "superlinear"
        return "sublinear" if self.slope.high < 1 - LINEAR_BAND else "not decided"

    @property
    def range_verdict(self) -> RangeVerdict | str:
        if self.ratio is None:
            return NO_SLOPE
        if self.ratio.high < FLAT_RATIO:
            return "flat"
        return "grows" if self.ratio.low > FLAT_RATIO else "not decided"


def assess(blocks: pd.DataFrame, first: int, last: int, seed: int) -> Assessed:
    """The statistics of one estimator's blocks. Each size's time is its fastest block, the least disturbed; a
    replicate resamples the blocks of every size with replacement and takes the fastest again, so the interval says
    how far the statistic moves when the fastest block is left out (it stays put unless every block drawn was
    slowed: under 1 in 10,000 replicates when 3 of 9 blocks were)."""
    table = blocks.pivot(index="n_samples", columns="block", values="single_s").sort_index()
    sizes = [int(n) for n in table.index]
    times = table.to_numpy()
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, times.shape[1], (BOOTSTRAP_REPLICATES, *times.shape))
    replicates = np.take_along_axis(times[None], picks, axis=2).min(axis=2)
    fastest = times.min(axis=1)
    fixed, per_sample_all = affine_fit(np.asarray(sizes, float), fastest)
    large = per_sample_sizes(sizes, fixed, per_sample_all)
    slope = per_sample = ratio = None
    if len(large) >= 2:
        at = [sizes.index(n) for n in large]
        samples = np.asarray(large, float)
        slope = percentile_interval(
            float(log_slopes(samples, fastest[at][None])[0]), log_slopes(samples, replicates[:, at])
        )
        per_sample = percentile_interval(
            affine_fit(samples, fastest[at])[1], _weighted_fits(samples, replicates[:, at])[1]
        )
    if first in sizes and last in sizes and first < last:
        i, j = sizes.index(first), sizes.index(last)
        ratio = percentile_interval(float(fastest[j] / fastest[i]), replicates[:, j] / replicates[:, i])
    return Assessed(fixed, per_sample_all, large, slope, per_sample, ratio)


def indistinguishable_from_fastest(rows: pd.DataFrame, value: str, low: str, high: str) -> list[str]:
    """The estimators (index) not clearly slower than the one with the smallest median: whose interval's low end
    is within `SPEED_MARGIN` of the fastest's high end."""
    fastest = rows[value].idxmin()
    return sorted(rows.index[rows[low] <= SPEED_MARGIN * rows.loc[fastest, high]])


def ordering_phrase(group: list[str]) -> str:
    names = ", ".join(f"`{n}`" for n in group)
    if len(group) == 1:
        return f"the fastest is {names}, by more than {SPEED_MARGIN}x on the intervals"
    return f"the fastest are {names}, not distinguishable from each other within {SPEED_MARGIN}x on the intervals"


def paper_range(sizes: list[int]) -> tuple[int, int]:
    """The first and last of the sizes within the paper's range."""
    within = [n for n in sizes if n <= PAPER_MAX_SAMPLES]
    return min(within), max(within)


def assessments(blocks: pd.DataFrame, sizes: list[int], seed: int) -> dict[str, Assessed]:
    first, last = paper_range(sizes)
    return {name: assess(group, first, last, seed) for name, group in blocks.groupby("estimator", sort=True)}


def tells_n_from_n_log_n(sizes: list[int]) -> bool:
    """Whether n log n's slope over `sizes` lies beyond `LINEAR_BAND`, so that "linear" there excludes it."""
    return model_slope(sizes, ALTERNATIVES["n log n"]) > 1 + LINEAR_BAND


def verdicts(table: pd.DataFrame, blocks: pd.DataFrame, sizes: list[int], seed: int) -> dict:
    """Every judgement the section states: the paper's claim (`dq`'s slope where its per-sample cost dominates) and
    whether those sizes tell n from n log n, each estimator's verdict over the paper's range, and which estimators
    are fastest at the paper's largest size, alone and batched. The other estimators' slopes are reported, not
    judged: a peer whose slope lies near the band's edge (scipy's, about 1.06 over 100,000-1,000,000 samples from
    caches) would be judged by the noise."""
    return _judged(table, assessments(blocks, sizes, seed), paper_range(sizes)[1])


def _judged(table: pd.DataFrame, assessed: dict[str, Assessed], last: int) -> dict:
    at_end = table[table.n_samples == last].set_index("estimator")
    dq = assessed.get("dq")
    return {
        "dq_slope": dq.slope_verdict if dq else None,
        "dq_tells_n_log_n": tells_n_from_n_log_n(dq.sizes) if dq and dq.slope else None,
        "paper_range": {name: a.range_verdict for name, a in assessed.items()},
        "fastest": indistinguishable_from_fastest(at_end, "ratio", "ratio_low", "ratio_high"),
        "fastest_batched": indistinguishable_from_fastest(
            at_end.dropna(subset=["per_problem_batched_s"]), "per_problem_batched_s", "batched_low_s", "batched_high_s"
        ),
    }


def _names(names: list[str]) -> str:
    return ", ".join(f"`{n}`" for n in names) or "none"


def _span(sizes: list[int]) -> str:
    return f"{sizes[0]:,}-{sizes[-1]:,}" if sizes else "none"


def _slope_cell(a: Assessed) -> str:
    return a.slope.scaled(1, 3) if a.slope else NO_SLOPE


def _paper_per_ours(a: Assessed) -> str:
    return f"{PAPER_SECONDS_PER_SAMPLE / a.per_sample.value:,.0f}" if a.per_sample and a.per_sample.value > 0 else "-"


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """Fig. 4 regenerated: times with intervals, the slope where the per-sample cost dominates, the paper's range,
    the per-sample comparison with the paper, and the gap to the benchmarks at the largest size."""
    table = ctx.csv(experiment.outputs["timing"].file)
    blocks = ctx.csv(experiment.outputs["blocks"].file)
    sizes = sorted(int(n) for n in table.n_samples.unique())
    first, last = paper_range(sizes)
    assessed = assessments(blocks, sizes, experiment.seed)
    judged = _judged(table, assessed, last)
    by_size = table.set_index(["estimator", "n_samples"])
    rows = []
    for name, a in assessed.items():
        start, end = by_size.loc[(name, first)], by_size.loc[(name, last)]
        rows.append(
            [
                f"`{name}`",
                Interval(start.median_s, start.low_s, start.high_s).scaled(1e6),
                Interval(end.median_s, end.low_s, end.high_s).scaled(1e6),
                f"{a.ratio.scaled(1, 2)}: {a.range_verdict}" if a.ratio else NO_SLOPE,
                Interval(end.ratio, end.ratio_low, end.ratio_high).scaled(1),
                Interval(end.per_problem_batched_s, end.batched_low_s, end.batched_high_s).scaled(1e6, 2),
                f"{a.fixed * 1e6:,.1f}",
                _span(a.sizes),
                _slope_cell(a),
                a.per_sample.scaled(1e9) if a.per_sample else "-",
                _paper_per_ours(a),
            ]
        )
    columns = [
        "estimator",
        f"one call, {first} samples (us)",
        f"one call, {last} samples (us)",
        f"{last} / {first} samples",
        f"one call, {last} samples, in A.T @ B passes",
        f"batched, {last} samples (us/problem)",
        "fixed cost (us)",
        "sizes where the per-sample cost dominates",
        "log-log slope there",
        "per sample there (ns)",
        "the paper's per sample over this",
    ]
    lines = [
        f"## Fig. 4: solution time against the number of samples (`{experiment.name}`)",
        "",
        f"![Fig. 4 regenerated]({ctx.link(experiment.figure)})",
        "",
        _protocol(experiment, table, first),
        "",
        markdown_table(pd.DataFrame(rows, columns=columns)),
        "",
        _method(first, last),
        "",
        _claim_sentence(assessed.get("dq")),
        _range_sentence(judged["paper_range"], first, last),
        _per_sample_sentence(assessed.get("dq")),
        conditions_sentence(_conditions(ctx, experiment)),
        paper_range_sentence(table, judged, last),
        "",
    ]
    return "\n".join(lines) + "\n"


def _protocol(experiment: Experiment, table: pd.DataFrame, first: int) -> str:
    timing = experiment.settings.timing
    on_wall = sorted(table[table.clock == "wall"].estimator.unique()) if "clock" in table else []
    wall = f" {_names(on_wall)} kept other threads busy and are timed on the wall clock." if on_wall else ""
    caps = "; ".join(f"`{name}` up to {cap:,} samples" for name, cap in sorted(timing.max_samples.items()))
    capped = f" Sizes are capped per estimator where one call takes seconds (`max_samples`): {caps}." if caps else ""
    return (
        f"{first} samples are {first} points; larger counts are equal numbers of points and unit directions (points "
        f"only for an estimator that takes no directions). Each size is timed in {timing.blocks} independent "
        f"blocks, each the fastest of at least {timing.calls} single calls ({timing.large_calls} from "
        f"{timing.large_from:,} samples; more where they fit in {timing.block_seconds:g} s, so that the fastest is "
        "a call no interference hit) including input validation, interleaved with the fastest of a reference, "
        "`A.T @ B` over two (samples, 3) arrays, every size in turn within a block. The compiled kernels run on "
        "one numba thread and the reference on one BLAS thread (threadpoolctl; provenance records the BLAS, its "
        "kernel and its default threads), and times are the calling thread's CPU time, which does not run while "
        f"another process holds the core: a preemption lengthens no timed call.{wall} The batched time is the "
        f"fastest call on many problems of that size (at most {timing.max_batch:,}, {timing.batch_elements:,} "
        f"samples, or what {timing.batch_seconds:g} s of single calls would solve) divided by their number."
        f"{capped} Each entry is the median over the blocks with its {CONFIDENCE:.0%} interval in brackets "
        "(distribution-free, from order statistics). The ratio to the reference is the machine-independent view: "
        "it carries across machines, seconds do not. CI diffs times only loosely."
    )


def _method(first: int, last: int) -> str:
    return (
        "The statistics below read each size's fastest block, the least disturbed (interference only ever adds "
        "time; the medians above show the spread). The fixed cost is a least-squares fit of time = fixed + per "
        "sample x samples to an estimator's fastest times over all its sizes, weighted for relative error; the "
        "sizes where the per-sample cost dominates are those where that fit's per-sample part is at least "
        f"{PER_SAMPLE_SHARE:.0%} of the call. There the log-log slope of time against samples (least squares) "
        "tells how the cost grows: 1 for a linear cost. Its interval, and those of the per-sample cost (the same "
        "affine fit over those sizes) and of the "
        f"{last} / {first} ratio, are {CONFIDENCE:.0%} percentile intervals from {BOOTSTRAP_REPLICATES:,} "
        "resamplings of the blocks of every size. A slope is linear when its whole interval lies within "
        f"{1 - LINEAR_BAND:g}-{1 + LINEAR_BAND:g}, superlinear or sublinear when it lies beyond, and not decided "
        f"otherwise. Over the paper's range ({first}-{last}) a fixed cost per call can hide any per-sample law, "
        f"so no slope there is called linear: a call is flat when the whole interval of t({last}) / "
        f"t({first}) lies below {FLAT_RATIO:.2f} (for an affine cost, the fixed part is then more than "
        f"{FIXED_MOST:.0%} of a {last}-sample call), grows when it lies above, and is not decided otherwise. The "
        "right panel of the figure shows the paper's range on linear axes."
    )


def _claim_sentence(dq: Assessed | None) -> str:
    if dq is None:
        return "- `dq` was not timed, so the paper's claim for it is not checked here."
    if dq.slope is None:
        return (
            "- **Linear in the number of samples, the paper's claim for DQ: not checked**: fewer than two sizes "
            f"have a per-sample part of at least {PER_SAMPLE_SHARE:.0%} of a `dq` call."
        )
    outcome = {"linear": "reproduces", "not decided": "not decided here"}.get(dq.slope_verdict, "does not reproduce")
    alternatives = ", ".join(f"{law} {model_slope(dq.sizes, cost):.3f}" for law, cost in ALTERNATIVES.items())
    told = (
        "all outside the band, so it tells n from each of them"
        if tells_n_from_n_log_n(dq.sizes)
        else "n log n inside the band, so these sizes cannot tell n from n log n"
    )
    return (
        f"- **Linear in the number of samples, the paper's claim for DQ: {outcome}** over {_span(dq.sizes)} "
        f"samples, where the per-sample part is at least {PER_SAMPLE_SHARE:.0%} of a call: the log-log slope of "
        f"`dq`'s time is {dq.slope.scaled(1, 3)} ({dq.slope_verdict}; the band is "
        f"{1 - LINEAR_BAND:g}-{1 + LINEAR_BAND:g}). Over the same sizes the slopes would be {alternatives}: {told}."
    )


def _range_sentence(judged: dict[str, str], first: int, last: int) -> str:
    groups = {v: sorted(n for n, w in judged.items() if w == v) for v in ("flat", "grows", "not decided")}
    return (
        f"- Over {first}-{last} samples: flat, the fixed cost dominates, {_names(groups['flat'])}; grows "
        f"{_names(groups['grows'])}; not decided {_names(groups['not decided'])}. The paper's range cannot show a "
        "per-sample law here, so none is called linear there."
    )


def _per_sample_sentence(dq: Assessed | None) -> str:
    if dq is None or dq.per_sample is None or dq.per_sample.value <= 0:
        return "- The per-sample cost of `dq` is not measured here, so it is not compared with the paper's."
    return (
        f"- **Per sample, slope against slope:** `dq` costs {dq.per_sample.scaled(1e9)} ns per sample here "
        f"({_span(dq.sizes)} samples), the paper about {PAPER_SECONDS_PER_SAMPLE * 1e3:.1f} ms on a "
        f"{PAPER_TIMING_MACHINE}: {PAPER_SECONDS_PER_SAMPLE / dq.per_sample.value:,.0f} times less. That factor "
        "is hardware and language (a 20 MHz 386 of 1991 with its coprocessor and the paper's program, against a "
        "compiled kernel on one core of this machine), not algorithm: the algorithm's claim is the slope above."
    )


def _conditions(ctx: ReportContext, experiment: Experiment) -> pd.DataFrame | None:
    output = experiment.outputs.get("conditions")
    return ctx.csv(output.file) if output is not None else None


def conditions_sentence(conditions: pd.DataFrame | None) -> str:
    """Why Fig. 4's time at the largest size differs from the benchmarks' (`results/benchmarks.md`: points only, on
    every thread), from the conditions the run timed side by side (`CONDITION_LABELS`)."""
    if conditions is None or conditions.empty:
        return "- Fig. 4's largest size was not timed under the benchmarks' conditions, so their gap is not explained."
    rows = conditions.set_index("condition")
    fig4, points, threads, alone = (rows.loc[c] for c in CONDITION_LABELS)
    name, n = f"`{fig4.estimator}`", int(fig4.n_samples)
    directions, own_points = int(fig4.n_directions), int(fig4.n_points)
    per_point, per_direction = alone.median_s / own_points, (fig4.median_s - alone.median_s) / max(directions, 1)
    return (
        f"- **Fig. 4 beside the benchmarks at {n:,} samples:** a {name} call takes {fig4.median_s * 1e3:,.1f} ms "
        f"here ({own_points:,} points and {directions:,} unit directions, one thread); the benchmarks time "
        f"{n:,} points without directions on every thread (`make bench`, results/benchmarks.md). The directions "
        f"make most of the difference: the same samples as points take {points.median_s * 1e3:,.1f} ms on one "
        f"thread in this run, a factor {fig4.median_s / points.median_s:,.1f} less. Fig. 4's points alone take "
        f"{alone.median_s * 1e3:,.1f} ms ({per_point * 1e9:,.1f} ns each), its unit directions "
        f"{per_direction * 1e9:,.1f} ns each: the kernel checks each direction's finiteness and length and sums "
        "the directions in one serial loop (estimators/compiled/sums.py), while the points' sums are a tight pass "
        f"in chunks. The rest is threads: on {int(threads.threads)} threads the points took "
        f"{threads.median_s * 1e3:,.1f} ms in this run (wall-clock, so the machine's other load shows in it)."
    )


def paper_range_sentence(table: pd.DataFrame, judged: dict, last: int) -> str:
    """The paper's largest size here, in reference passes: the spread of call times and which are fastest where the
    intervals say so."""
    at_end = table[table.n_samples == last].set_index("estimator")
    return (
        f"- At {last} samples a call costs {at_end.ratio.min():,.1f}-{at_end.ratio.max():,.1f} passes of `A.T @ B` "
        f"({at_end.median_s.min() * 1e6:,.1f}-{at_end.median_s.max() * 1e6:,.1f} us here); "
        f"{ordering_phrase(judged['fastest'])}; batched, {ordering_phrase(judged['fastest_batched'])}."
    )


def draw(table: pd.DataFrame) -> plt.Figure:
    """Left: log-log solution time against samples (single calls, batched per problem, the paper's 1 ms/sample).
    Right: single calls over the paper's range on linear axes with their 95% intervals, for the estimators within
    `LINEAR_PANEL_SPREAD` of the fastest (on one linear axis with slower ones their slope would not show)."""
    figure, (axes, linear) = plt.subplots(
        1, 2, figsize=(11, 5.6), gridspec_kw={"width_ratios": [1.4, 1]}, layout="constrained"
    )
    in_range = table[table["n_samples"] <= PAPER_MAX_SAMPLES]
    slowest = in_range.groupby("estimator").median_s.max()
    shown = slowest[slowest <= LINEAR_PANEL_SPREAD * slowest.min()].index
    for i, (name, rows) in enumerate(table.groupby("estimator", sort=True)):
        color = f"C{i}"
        points_only = (rows["n_directions"] == 0).all() and (rows["n_samples"] > 3).any()
        label = name + (" (points only)" if points_only else "")
        axes.plot(rows["n_samples"], rows["median_s"], "o-", color=color, ms=3, label=f"{label}: one call")
        batched = rows.dropna(subset=["per_problem_batched_s"])
        axes.plot(
            batched["n_samples"],
            batched["per_problem_batched_s"],
            "s--",
            color=color,
            ms=2.5,
            lw=0.8,
            alpha=0.7,
            label=f"{label}: per problem, batched",
        )
        if name in shown:
            small = rows[rows["n_samples"] <= PAPER_MAX_SAMPLES]
            median = small["median_s"] * 1e6
            spread = [median - small["low_s"] * 1e6, small["high_s"] * 1e6 - median]
            linear.errorbar(
                small["n_samples"], median, yerr=spread, fmt="o-", color=color, ms=3, capsize=2, label=label
            )
    samples = sorted(table["n_samples"].unique())
    axes.plot(
        samples,
        [PAPER_SECONDS_PER_SAMPLE * n for n in samples],
        "k:",
        lw=1.5,
        label=f"paper: about {PAPER_SECONDS_PER_SAMPLE * 1e3:.1f} ms per sample on a {PAPER_TIMING_MACHINE}",
    )
    axes.set(
        xscale="log",
        yscale="log",
        xlabel="samples (3 points; then equal numbers of points and directions)",
        ylabel="solution time (s)",
        title="Fig. 4 regenerated: solution time against the number of samples",
    )
    axes.grid(True, which="major", alpha=0.3)
    # Two entries per estimator: below both panels, where they do not cover the curves or the other panel.
    figure.legend(*axes.get_legend_handles_labels(), fontsize=6, ncol=4, loc="outside lower center")
    linear.set(
        xlabel="samples",
        ylabel="one call (us)",
        title=f"The paper's range on linear axes\n(estimators within {LINEAR_PANEL_SPREAD:.0f}x of the fastest)",
        ylim=(0, None),
    )
    linear.grid(True, alpha=0.3)
    linear.legend(fontsize=6)
    return fit(figure)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["timing"].file))


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    return []
