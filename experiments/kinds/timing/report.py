"""The report section and figure of a timing experiment (the paper's Fig. 4), from the result files."""

import numpy as np
import pandas as pd

from ... import published
from ...config import Experiment
from ...figures import plt
from ...markdown import table as markdown_table
from ...published import PAPER_SECONDS_PER_SAMPLE, PAPER_TIMING_MACHINE

LINEAR_FIT = 0.5
"""The report calls the timing linear when an affine fit is within 50% of every measured median."""

PAPER_MAX_SAMPLES = 30
"""The paper's Fig. 4 spans 3 to about 30 samples."""

LINEAR_PANEL_SPREAD = 10.0


def section(ctx, experiment: Experiment) -> str:
    """Fig. 4 regenerated: times, the affine fit, and whether the paper's linearity reproduces."""
    settings = experiment.settings
    table = ctx.csv(experiment.outputs["timing"].file)
    lines = [
        f"## Fig. 4: solution time against the number of samples (`{experiment.name}`)",
        "",
        f"![Fig. 4 regenerated]({ctx.link(experiment.figure)})",
        "",
        "3 samples are 3 points; larger counts are equal numbers of points and unit directions (points only for "
        f"an estimator that takes no directions). Each time is the median of repeated single calls "
        f"({settings.timing.repeats} repeats, {settings.timing.large_repeats} from "
        f"{settings.timing.large_from:,} samples), including input validation; the batched time is one call on "
        "many problems of that size divided by their number. Wall-clock times vary from run to run, so CI diffs "
        "them only loosely.",
        "",
    ]
    paper_range = [n for n in settings.sizes if n <= PAPER_MAX_SAMPLES]
    rows, deviations, fixed_shares = [], [], {}
    for name, group in table.groupby("estimator"):
        group = group.set_index("n_samples")
        fixed, per_sample, deviation = affine_fit(group.index.to_numpy(float), group.median_s.to_numpy())
        in_range = group.loc[paper_range]
        paper_fixed, paper_per_sample, _ = affine_fit(in_range.index.to_numpy(float), in_range.median_s.to_numpy())
        deviations.append(deviation)
        at_paper_end = group.loc[paper_range[-1]]
        if paper_per_sample > 0:
            fixed_shares[name] = paper_fixed / (paper_fixed + paper_per_sample * paper_range[-1])
        rows.append(
            [
                f"`{name}`",
                f"{group.loc[paper_range[0], 'median_s'] * 1e6:.1f}",
                f"{at_paper_end.median_s * 1e6:.1f}",
                f"{at_paper_end.per_problem_batched_s * 1e6:.2f}",
                f"{fixed * 1e6:.1f}",
                f"{per_sample * 1e9:.1f}",
                f"{paper_fixed * 1e6:.1f}",
                f"{paper_per_sample * 1e9:.0f}",
                f"{deviation:.0%}",
                f"{published.PAPER_SECONDS_PER_SAMPLE * paper_range[-1] / at_paper_end.median_s:,.0f}",
            ]
        )
    n_max = max(settings.sizes)
    fits = dict(zip(sorted(table.estimator.unique()), deviations, strict=True))
    linear = sorted(n for n, d in fits.items() if d <= LINEAR_FIT)
    others = sorted(n for n in fits if n not in linear)
    lines += [
        markdown_table(
            pd.DataFrame(
                rows,
                columns=[
                    "estimator",
                    f"one call, {paper_range[0]} samples (us)",
                    f"one call, {paper_range[-1]} samples (us)",
                    f"batched, {paper_range[-1]} samples (us/problem)",
                    "fixed cost (us)",
                    "per sample (ns)",
                    f"fixed cost, {paper_range[0]}-{paper_range[-1]} samples (us)",
                    f"per sample, {paper_range[0]}-{paper_range[-1]} samples (ns)",
                    "worst deviation from the affine fit",
                    f"faster than the paper at {paper_range[-1]} samples by",
                ],
            )
        ),
        "",
        "The fixed and per-sample costs are a least-squares fit of time = fixed + per sample x samples to the "
        "single-call medians, weighted for relative error, over all sizes and over the paper's range alone; the "
        "deviation column is the largest relative distance of a measured median from the line over all sizes. "
        "The right panel of the figure shows the paper's range on linear axes, where the per-sample slope is "
        "visible beside the fixed cost of a call.",
        "",
        (
            f"- **Linear in the number of samples, the paper's claim for DQ: reproduces.** The affine model fits "
            f"`dq` within {fits['dq']:.0%} from {min(settings.sizes)} to {n_max:,} samples."
            if fits.get("dq", np.inf) <= LINEAR_FIT
            else f"- **Linear in the number of samples, the paper's claim for DQ: not clean here.** The affine model "
            f"misses a `dq` median by {fits.get('dq', float('nan')):.0%}."
        ),
        f"- Within {LINEAR_FIT:.0%} of an affine fit: {', '.join(f'`{n}`' for n in linear) or 'none'}"
        + (f"; not: {', '.join(f'`{n}` ({fits[n]:.0%})' for n in others)}" if others else "")
        + ".",
        paper_range_sentence(table, paper_range, fixed_shares),
        "",
    ]
    return "\n".join(lines) + "\n"


def paper_range_sentence(table: pd.DataFrame, paper_range: list[int], fixed_shares: dict[str, float]) -> str:
    """How the paper's range looks here: the spread of call times and how much of a call the fixed cost is."""
    at_end = table[table.n_samples == paper_range[-1]].set_index("estimator").median_s
    flat = sorted(set(table.estimator) - set(fixed_shares))
    shares = (
        f"the fixed part of the fit over that range (the call from Python, input checks, the small solve) is "
        f"{min(fixed_shares.values()):.0%}-{max(fixed_shares.values()):.0%} of a {paper_range[-1]}-sample call"
        if fixed_shares
        else "no estimator's time grows measurably over that range"
    )
    if flat and fixed_shares:
        verb = "has" if len(flat) == 1 else "have"
        shares += f"; {', '.join(f'`{n}`' for n in flat)} {verb} no measurable growth there (fitted slope below 0)"
    return (
        f"- In the paper's range ({paper_range[0]}-{paper_range[-1]} samples) a {paper_range[-1]}-sample call "
        f"costs {at_end.min() * 1e6:.1f} us (`{at_end.idxmin()}`) to {at_end.max() * 1e6:.1f} us "
        f"(`{at_end.idxmax()}`), and {shares}. On the paper's 386 each sample cost about 1 ms and the fixed cost "
        "was negligible. Absolute times are not comparable across 35 years of hardware; the reference line of "
        "the left panel marks the paper's."
    )


def affine_fit(samples: np.ndarray, seconds: np.ndarray) -> tuple[float, float, float]:
    """(fixed, per_sample, worst relative deviation) of seconds ~ fixed + per_sample * samples."""
    design = np.column_stack([np.ones_like(samples), samples]) / seconds[:, None]
    (fixed, per_sample), *_ = np.linalg.lstsq(design, np.ones_like(seconds), rcond=None)
    deviation = np.abs((fixed + per_sample * samples) / seconds - 1).max()
    return float(fixed), float(per_sample), float(deviation)


def draw(table: pd.DataFrame) -> plt.Figure:
    """Left: log-log solution time against samples (single calls, batched per problem, the paper's 1 ms/sample).
    Right: single calls over the paper's range on linear axes, for the estimators within `LINEAR_PANEL_SPREAD` of
    the fastest (on one linear axis with slower ones their slope would not show)."""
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
            linear.plot(small["n_samples"], small["median_s"] * 1e6, "o-", color=color, ms=3, label=label)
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
