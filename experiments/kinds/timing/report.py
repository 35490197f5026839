"""The report section and figure of a timing experiment (the paper's Fig. 4), from the result files.

Every verdict is taken on intervals, so that noise of the measured size cannot flip it: a time is the median of
independent blocks with its 95% interval (`run.py`), the affine fit's costs and its worst deviation come with
bootstrap intervals over those blocks, and an ordering of estimators is stated only where the intervals separate
them. `verdicts` collects every judgement the section states; tests hold it fixed under such noise.
"""

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd

from ...config import Experiment
from ...figures import plt
from ...markdown import table as markdown_table
from ...published import PAPER_SECONDS_PER_SAMPLE, PAPER_TIMING_MACHINE
from ...stats import median_interval

LINEAR_WITHIN = 1.0
"""Linear means: the affine fit is within a factor 1 + LINEAR_WITHIN (2) of the median time at every size. Over the
six decades of sizes any other power law misses by orders of magnitude, while caches and memory bandwidth move a
linear cost by tens of percent. The verdict is "linear" when the worst deviation's whole 95% interval is inside,
"not linear" when it is all outside, else not decided."""

SPEED_MARGIN = 1.5
"""One estimator is called faster than another only when its interval lies more than this factor below the
other's: closer than that, a loaded machine or another CPU can swap them."""

PAPER_MAX_SAMPLES = 30
"""The paper's Fig. 4 spans 3 to about 30 samples."""

LINEAR_PANEL_SPREAD = 10.0

BOOTSTRAP_REPLICATES = 1000
CONFIDENCE = 0.95

Verdict = Literal["linear", "not linear", "not decided"]


@dataclass(frozen=True)
class Interval:
    value: float
    low: float
    high: float

    def scaled(self, factor: float, digits: int = 1) -> str:
        value, low, high = (f"{x * factor:,.{digits}f}" for x in (self.value, self.low, self.high))
        return f"{value} ({low} to {high})"

    def percent(self) -> str:
        return f"{self.value:.0%} ({self.low:.0%}-{self.high:.0%})"


@dataclass(frozen=True)
class Fit:
    """time = fixed + per_sample x samples over some sizes, with bootstrap intervals over the blocks."""

    fixed: Interval
    per_sample: Interval
    deviation: Interval  # the worst relative distance of a size's median from the line

    @property
    def verdict(self) -> Verdict:
        if self.deviation.high <= LINEAR_WITHIN:
            return "linear"
        return "not linear" if self.deviation.low > LINEAR_WITHIN else "not decided"


def _weighted_fits(samples: np.ndarray, seconds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fixed, per_sample, worst deviation) of each row of `seconds` (replicates x sizes), fitted for relative
    error: least squares of (fixed + per_sample n) / t - 1."""
    a, b = 1 / seconds, samples / seconds  # rows of the design matrix, per replicate
    aa, ab, bb = (a * a).sum(-1), (a * b).sum(-1), (b * b).sum(-1)
    ay, by = a.sum(-1), b.sum(-1)
    determinant = aa * bb - ab * ab
    fixed, per_sample = (bb * ay - ab * by) / determinant, (aa * by - ab * ay) / determinant
    fitted = np.maximum(fixed[..., None] + per_sample[..., None] * samples, 1e-300)
    deviation = np.maximum(fitted / seconds, seconds / fitted).max(-1) - 1  # the worst factor, less 1
    return fixed, per_sample, deviation


def affine_fit(samples: np.ndarray, seconds: np.ndarray) -> tuple[float, float, float]:
    """(fixed, per_sample, worst relative deviation) of seconds ~ fixed + per_sample * samples."""
    fixed, per_sample, deviation = _weighted_fits(np.asarray(samples, float), np.asarray(seconds, float)[None])
    return float(fixed[0]), float(per_sample[0]), float(deviation[0])


def fit(blocks: pd.DataFrame, sizes: list[int], seed: int) -> Fit:
    """The affine fit to the median block times at `sizes`. The costs' intervals are percentile intervals from
    resampling the blocks of every size (a fixed seed: the report is a function of the result files); the worst
    deviation's interval is its range as each size's median moves within its own 95% interval (lack of fit
    judged against the measured spread)."""
    table = blocks.pivot(index="n_samples", columns="block", values="single_s").loc[sizes].to_numpy()
    samples = np.asarray(sizes, float)
    fixed, per_sample, deviation = (float(x[0]) for x in _weighted_fits(samples, np.median(table, axis=1)[None]))
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, table.shape[1], (BOOTSTRAP_REPLICATES, *table.shape))
    replicates = np.median(np.take_along_axis(table[None], picks, axis=2), axis=2)
    fixed_spread, per_sample_spread, _ = _weighted_fits(samples, replicates)
    tail = 100 * (1 - CONFIDENCE) / 2

    def interval(value: float, spread: np.ndarray) -> Interval:
        return Interval(value, *(float(q) for q in np.percentile(spread, [tail, 100 - tail])))

    fitted = max(fixed, 1e-300) + per_sample * samples
    low, high = np.array([median_interval(row, CONFIDENCE)[1:] for row in table]).T
    at_ends = np.maximum(np.maximum(fitted / low, low / fitted), np.maximum(fitted / high, high / fitted))
    inside = (low <= fitted) & (fitted <= high)
    closest = np.where(inside, 1.0, np.minimum(np.maximum(fitted / low, low / fitted),
                                               np.maximum(fitted / high, high / fitted)))  # fmt: skip
    worst = Interval(deviation, float(closest.max() - 1), float(at_ends.max() - 1))
    return Fit(interval(fixed, fixed_spread), interval(per_sample, per_sample_spread), worst)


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


def verdicts(table: pd.DataFrame, blocks: pd.DataFrame, sizes: list[int], seed: int) -> dict:
    """Every judgement the section states: the paper's claim (`dq` linear over all sizes), linearity per estimator
    over the paper's range, and which estimators are fastest at the paper's largest size, alone and batched.
    Over all sizes the other estimators' deviations are reported, not judged: a peer whose cost departs from a
    line by about the threshold (open3d's, from caches at 1,000,000 points) would be judged by the noise."""
    return _judged(table, _fits(blocks, sizes, seed), max(n for n in sizes if n <= PAPER_MAX_SAMPLES))


def _judged(table: pd.DataFrame, fits: dict[str, tuple[Fit, Fit]], last: int) -> dict:
    at_end = table[table.n_samples == last].set_index("estimator")
    return {
        "dq_linear": fits["dq"][0].verdict if "dq" in fits else None,
        "linear_in_paper_range": {name: fit_paper.verdict for name, (_, fit_paper) in fits.items()},
        "fastest": indistinguishable_from_fastest(at_end, "ratio", "ratio_low", "ratio_high"),
        "fastest_batched": indistinguishable_from_fastest(
            at_end.dropna(subset=["per_problem_batched_s"]), "per_problem_batched_s", "batched_low_s", "batched_high_s"
        ),
    }


def _fits(blocks: pd.DataFrame, sizes: list[int], seed: int) -> dict[str, tuple[Fit, Fit]]:
    paper_range = [n for n in sizes if n <= PAPER_MAX_SAMPLES]
    return {
        name: (fit(group, sizes, seed), fit(group, paper_range, seed))
        for name, group in blocks.groupby("estimator", sort=True)
    }


def _names(names: list[str]) -> str:
    return ", ".join(f"`{n}`" for n in names) or "none"


def section(ctx, experiment: Experiment) -> str:
    """Fig. 4 regenerated: times with intervals, the affine fit with intervals, and the verdicts taken on them."""
    settings = experiment.settings
    timing = settings.timing
    table = ctx.csv(experiment.outputs["timing"].file)
    blocks = ctx.csv(experiment.outputs["blocks"].file)
    sizes = sorted(table.n_samples.unique())
    paper_range = [n for n in sizes if n <= PAPER_MAX_SAMPLES]
    first, last, n_max = paper_range[0], paper_range[-1], max(sizes)
    fits = _fits(blocks, sizes, experiment.seed)
    judged = _judged(table, fits, last)
    by_size = table.set_index(["estimator", "n_samples"])
    rows = []
    for name, (fit_all, fit_paper) in fits.items():
        start, end = by_size.loc[(name, first)], by_size.loc[(name, last)]
        rows.append([
            f"`{name}`",
            Interval(start.median_s, start.low_s, start.high_s).scaled(1e6),
            Interval(end.median_s, end.low_s, end.high_s).scaled(1e6),
            Interval(end.ratio, end.ratio_low, end.ratio_high).scaled(1),
            Interval(end.per_problem_batched_s, end.batched_low_s, end.batched_high_s).scaled(1e6, 2),
            fit_all.fixed.scaled(1e6), fit_all.per_sample.scaled(1e9),
            fit_paper.fixed.scaled(1e6), fit_paper.per_sample.scaled(1e9, 0),
            fit_all.deviation.percent(),
            f"{fit_paper.deviation.percent()}: {fit_paper.verdict}",
            f"{PAPER_SECONDS_PER_SAMPLE * last / end.median_s:,.0f}",
        ])  # fmt: skip
    columns = [
        "estimator",
        f"one call, {first} samples (us)",
        f"one call, {last} samples (us)",
        f"one call, {last} samples, in A.T @ B passes",
        f"batched, {last} samples (us/problem)",
        "fixed cost (us)",
        "per sample (ns)",
        f"fixed cost, {first}-{last} samples (us)",
        f"per sample, {first}-{last} samples (ns)",
        f"worst deviation from the fit, {first}-{n_max:,}",
        f"worst deviation from the fit, {first}-{last}",
        f"faster than the paper at {last} samples by",
    ]
    lines = [
        f"## Fig. 4: solution time against the number of samples (`{experiment.name}`)",
        "",
        f"![Fig. 4 regenerated]({ctx.link(experiment.figure)})",
        "",
        f"{first} samples are {first} points; larger counts are equal numbers of points and unit directions (points "
        "only for an estimator that takes no directions). Each size is timed in "
        f"{timing.blocks} independent blocks, each the fastest of at least {timing.calls} single calls "
        f"({timing.large_calls} from {timing.large_from:,} samples; more where they fit in "
        f"{timing.block_seconds:g} s, so that the fastest outlasts short interference) including input "
        "validation, interleaved with the fastest of a reference, `A.T @ B` over two (samples, 3) arrays; the "
        "batched time is one call "
        "on many problems of that size divided by their number. Each entry is the median over the blocks with its "
        f"{CONFIDENCE:.0%} interval in brackets (distribution-free, from order statistics). The ratio to the "
        "reference is the machine-independent view: it carries across machines, seconds do not. CI diffs "
        "wall-clock times only loosely.",
        "",
        markdown_table(pd.DataFrame(rows, columns=columns)),
        "",
        "The fixed and per-sample costs are a least-squares fit of time = fixed + per sample x samples to the "
        f"median times, weighted for relative error, over all sizes and over the paper's range ({first}-{last}); "
        f"their intervals are {CONFIDENCE:.0%} percentile intervals from {BOOTSTRAP_REPLICATES:,} resamplings of "
        "the blocks. The worst deviation is the largest factor between the line and a size's median, less 1; its "
        "interval is its range as every median moves within its own interval (the fit's lack of fit against the "
        "measured spread). A fit is "
        f"called linear when the whole interval of its worst deviation lies within a factor {1 + LINEAR_WITHIN:g} "
        "(over six decades of sizes any other power law misses by orders of magnitude), not linear when it lies "
        "beyond, and not decided otherwise: noise of the size the blocks show does not move a decided verdict. In "
        "the paper's range the fixed cost of a call dominates, so linearity there says little; the whole range "
        "carries the claim. The right panel of the figure shows the paper's range on linear axes.",
        "",
        _claim_sentence(fits.get("dq"), first, last, n_max),
        _linear_sentence(judged["linear_in_paper_range"], f"{first}-{last}"),
        paper_range_sentence(table, judged, fits, first, last),
        "",
    ]
    return "\n".join(lines) + "\n"


def _claim_sentence(fits: tuple[Fit, Fit] | None, first: int, last: int, n_max: int) -> str:
    if fits is None:
        return "- `dq` was not timed, so the paper's claim for it is not checked here."
    fit_all, fit_paper = fits
    outcome = {"linear": "reproduces", "not linear": "does not reproduce", "not decided": "not decided here"}
    return (
        f"- **Linear in the number of samples, the paper's claim for DQ: {outcome[fit_all.verdict]}** from "
        f"{first} to {n_max:,} samples: the affine fit's worst deviation from a `dq` median is "
        f"{fit_all.deviation.percent()}; over the paper's range ({first}-{last}) it is "
        f"{fit_paper.deviation.percent()} ({fit_paper.verdict})."
    )


def _linear_sentence(judged: dict[str, Verdict], span: str) -> str:
    groups = {v: sorted(n for n, w in judged.items() if w == v) for v in ("linear", "not linear", "not decided")}
    return (
        f"- Over {span} samples: linear {_names(groups['linear'])}; not linear {_names(groups['not linear'])}; "
        f"not decided {_names(groups['not decided'])}."
    )


def paper_range_sentence(table: pd.DataFrame, judged: dict, fits: dict[str, tuple[Fit, Fit]], first: int,
                         last: int) -> str:  # fmt: skip
    """The paper's range here, in reference passes: the spread of call times, which are fastest where the intervals
    say so, and how much of a call the fitted fixed cost is (a negative fitted slope counts as none)."""
    at_end = table[table.n_samples == last].set_index("estimator")
    shares = [f.fixed.value / (f.fixed.value + max(f.per_sample.value, 0.0) * last) for _, f in fits.values()]
    return (
        f"- In the paper's range a {last}-sample call costs {at_end.ratio.min():,.1f}-{at_end.ratio.max():,.1f} "
        f"passes of `A.T @ B` ({at_end.median_s.min() * 1e6:,.1f}-{at_end.median_s.max() * 1e6:,.1f} us here); "
        f"{ordering_phrase(judged['fastest'])}; batched, {ordering_phrase(judged['fastest_batched'])}. The fitted "
        f"fixed cost is {min(shares):.0%}-{max(shares):.0%} of a {last}-sample call. On the paper's 386 each "
        "sample cost about 1 ms and the fixed cost was negligible; the reference line of the left panel marks that."
    )


def draw(table: pd.DataFrame) -> plt.Figure:
    """Left: log-log solution time against samples (single calls, batched per problem, the paper's 1 ms/sample).
    Right: single calls over the paper's range on linear axes with their 95% intervals, for the estimators within
    `LINEAR_PANEL_SPREAD` of the fastest (on one linear axis with slower ones their slope would not show)."""
    figure, (axes, linear) = plt.subplots(1, 2, figsize=(11, 5), gridspec_kw={"width_ratios": [1.4, 1]})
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
            linear.errorbar(small["n_samples"], median, yerr=spread, fmt="o-", color=color, ms=3, capsize=2,
                            label=label)  # fmt: skip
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
    axes.legend(fontsize=6, ncol=2, loc="upper left")
    linear.set(
        xlabel="samples",
        ylabel="one call (us)",
        title=f"The paper's range on linear axes\n(estimators within {LINEAR_PANEL_SPREAD:.0f}x of the fastest)",
        ylim=(0, None),
    )
    linear.grid(True, alpha=0.3)
    linear.legend(fontsize=6)
    figure.tight_layout()
    return figure


def figure(ctx, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["timing"].file))


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    return []
