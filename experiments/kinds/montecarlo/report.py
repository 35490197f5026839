"""The report section of a monte-carlo experiment: the paper's Table 3 regenerated beside the first-order
prediction, the protocol's limits and the published values, with every verdict computed from the result files."""

import numpy as np
import pandas as pd
from matplotlib.ticker import NullFormatter

from ... import published
from ...config import Experiment
from ...figures import plt
from ...markdown import number
from ...markdown import table as markdown_table
from ...models import feeder
from ...stats import SAME_TO_ROUNDING_DEG
from . import PARAMETERS

LABELS = {"x": "x", "y": "y", "z": "z", "theta_deg": "theta (deg)"}
NOT_ATTAINABLE = 1e-3
"""A published value the stated aggregation reaches with probability below this, even with every point set at
the limit of the protocol, is called not attainable; below UNLIKELY, unlikely."""
UNLIKELY = 0.05
REGENERATED = "dq"  # the estimator whose column stands for all the exact ones (they agree to rounding)


def section(ctx, experiment: Experiment) -> str:
    """The paper's Table 3 regenerated beside the published values, and what reproduces."""
    settings = experiment.settings
    sd = ctx.csv(experiment.outputs["sd"].file)
    agreement = ctx.csv(experiment.outputs["agreement"].file)
    limits = ctx.csv(experiment.outputs["limits"].file)
    m, t = settings.motion, settings.trials
    shown = REGENERATED if REGENERATED in set(sd.estimator) else sorted(sd.estimator)[0]
    lines = [
        f"## Table 3: standard deviation of the estimated location (`{experiment.name}`)",
        "",
        f"Protocol, as in the paper: N = {', '.join(map(str, settings.sizes))} points drawn without replacement "
        f"from the Feeder stand-in's {len(feeder().vertices)} vertices; {t.point_sets} point sets per N, each "
        f"measured {t.noise_draws} times; true motion {m.angle_deg:g} degrees about "
        f"({', '.join(f'{a:g}' for a in m.axis)}) then translation ({', '.join(f'{v:g}' for v in m.translation)}); "
        f"Gaussian noise of sigma {settings.noise.sigma:g} on every measured coordinate; all weights 1; "
        f"seed {experiment.seed}.",
        "",
        f"Aggregation (the paper says only that the standard deviations are computed from each set's "
        f"{t.noise_draws} draws): the standard deviation (ddof = {settings.aggregation.ddof}) over the "
        f"{t.noise_draws} noise draws of each point set, averaged over the {t.point_sets} sets. theta is the "
        "rotation angle of the estimated rotation, in degrees.",
        "",
        f"![Table 3 regenerated]({ctx.link(experiment.figure)})" if experiment.figure else "",
        "",
        "Per cell: the regenerated value with its 95% interval (bootstrap over the point sets and, within each, "
        "the draws); the first-order prediction, the expected value of the same aggregate for the same point "
        "sets from `estimators.covariance` (the Cramer-Rao bound, Sec. 15 of the design notes); the limit, the "
        "lowest first-order sd that any N points in the Feeder's box allow, for any origin and any order of the "
        "box's sides; the published value with the ratio regenerated / published and its interval; and whether "
        f"the stated aggregation can fall to the published value: P is the probability that it does even with "
        f"every point set at the limit (not attainable below P = {NOT_ATTAINABLE:g}, unlikely below "
        f"{UNLIKELY:g}). The SVD columns compare `arun-svd` with the published SVD.",
        "",
        markdown_table(_cells_table(sd, limits, shown, settings.sizes)),
        "",
        _agreement_sentence(sd, shown),
        "",
        "Every estimator's regenerated values, with their 95% intervals:",
        "",
        markdown_table(_estimators_table(sd, settings.sizes)),
        "",
    ]
    pooled = sd[sd.estimator == shown][["n_points", *(f"pooled_sd_{p}" for p in PARAMETERS)]].copy()
    pooled.columns = ["N", *(f"pooled {LABELS[p]}" for p in PARAMETERS)]
    for column in pooled.columns[1:]:
        pooled[column] = pooled[column].map(number)
    lines += [
        f"Pooled over all {t.point_sets * t.noise_draws} trials (`{shown}`), which adds the spread between point sets:",
        "",
        markdown_table(pooled),
        "",
        "### What reproduces and what does not",
        "",
        *verdicts(sd, agreement, limits, experiment),
    ]
    return "\n".join(lines) + "\n"


def _interval(value: float, low: float, high: float) -> str:
    return f"{number(value)} ({number(low)}-{number(high)})"


def feasibility(row) -> str:
    """The verdict on one published cell, from the probability of reaching it at the limit."""
    if row.probability_at_most < NOT_ATTAINABLE:
        return f"**not attainable** (P = {row.probability_at_most:.1g})"
    if row.probability_at_most < UNLIKELY:
        return f"unlikely (P = {row.probability_at_most:.2g})"
    return "attainable"


def _cells_table(sd: pd.DataFrame, limits: pd.DataFrame, shown: str, sizes: list[int]) -> pd.DataFrame:
    rows = []
    for n in sizes:
        for p in PARAMETERS:
            ours = sd[(sd.estimator == shown) & (sd.n_points == n)].iloc[0]
            row = [n, LABELS[p], _interval(ours[f"sd_{p}"], ours[f"sd_{p}_low"], ours[f"sd_{p}_high"]),
                   number(ours[f"predicted_sd_{p}"])]  # fmt: skip
            cell = limits[(limits.n_points == n) & (limits.parameter == p)].set_index("method")
            row.append(number(cell.limit.iloc[0]) if len(cell) else "-")
            for method, name in (("DQ", shown), ("SVD", "arun-svd")):
                estimate = sd[(sd.estimator == name) & (sd.n_points == n)]
                if method not in cell.index or estimate.empty:
                    row += ["-", "-", "-"]
                    continue
                value, e = cell.loc[method, "published"], estimate.iloc[0]
                ratio = _interval(e[f"sd_{p}"] / value, e[f"sd_{p}_low"] / value, e[f"sd_{p}_high"] / value)
                row += [number(value), ratio, feasibility(cell.loc[method])]
            rows.append(row)
    columns = ["N", "parameter", f"`{shown}` (95%)", "first order", "limit", "published DQ", "ratio (95%)",
               "DQ attainable?", "published SVD", "`arun-svd` ratio (95%)", "SVD attainable?"]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)


def _estimators_table(sd: pd.DataFrame, sizes: list[int]) -> pd.DataFrame:
    rows = []
    for n in sizes:
        for row in sd[sd.n_points == n].to_dict("records"):
            cells = [_interval(row[f"sd_{p}"], row[f"sd_{p}_low"], row[f"sd_{p}_high"]) for p in PARAMETERS]
            rows.append([n, f"`{row['estimator']}`", *cells])
    return pd.DataFrame(rows, columns=["N", "estimator", *(LABELS[p] for p in PARAMETERS)])


def _agreement_sentence(sd: pd.DataFrame, shown: str) -> str:
    columns = [f"sd_{p}" for p in PARAMETERS]
    reference = sd[sd.estimator == shown].set_index("n_points")[columns]
    others = [name for name in sorted(set(sd.estimator)) if name != shown]
    if not others:
        return ""
    spread = max(float((sd[sd.estimator == o].set_index("n_points")[columns] / reference - 1).abs().max().max())
                 for o in others)  # fmt: skip
    same = spread < 1e-6
    return (
        f"The other estimators ({', '.join(f'`{o}`' for o in others)}) give standard deviations within a relative "
        f"{spread:.1g} of `{shown}`'s: {'the same to rounding' if same else 'they differ beyond rounding'}."
    )


def verdicts(sd: pd.DataFrame, agreement: pd.DataFrame, limits: pd.DataFrame, experiment: Experiment) -> list[str]:
    """The section's conclusions, each from the data by a condition stated here."""
    lines = []
    names = set(sd.estimator)
    if {"dq", "arun-svd"} <= names:
        lines += _same_answer(agreement, experiment)
        lines += _translation_advantage(sd, experiment)
    else:
        lines.append("- `dq` and `arun-svd` are not both in the results, so the two methods cannot be compared.")
    shown = REGENERATED if REGENERATED in names else sorted(names)[0]
    lines += _prediction(sd, shown)
    lines += _infeasible(limits)
    lines += _rotation(sd, shown, experiment)
    lines += [
        "- **The Feeder is a reconstruction.** The paper publishes only its vertex count and size; how much its "
        "geometry and origin can move these numbers is measured in the sensitivity study below, and the limits "
        "above hold for any geometry in the box.",
        "",
    ]
    return lines


def _same_answer(agreement: pd.DataFrame, experiment: Experiment) -> list[str]:
    settings = experiment.settings
    rows = agreement[agreement.estimator == "dq"]
    trials = settings.trials.point_sets * settings.trials.noise_draws * len(settings.sizes)
    rotation, translation = rows.max_rotation_difference_deg.max(), rows.max_translation_difference.max()
    if rotation <= SAME_TO_ROUNDING_DEG:
        return [
            f"- **DQ and SVD give the same answer.** Over all {trials} trials the largest difference between `dq` "
            f"and `{rows.reference.iloc[0]}` is {translation:.2g} in translation and {rotation:.2g} degrees in "
            f"rotation, within rounding ({SAME_TO_ROUNDING_DEG:g} degrees). With points only and equal weights "
            "both minimise the same cost (Eggert, Lorusso & Fisher 1997 found the same)."
        ]
    return [
        f"- **DQ and SVD give different answers:** up to {rotation:.2g} degrees in rotation and {translation:.2g} "
        f"in translation over {trials} trials, beyond rounding ({SAME_TO_ROUNDING_DEG:g} degrees)."
    ]


def _translation_advantage(sd: pd.DataFrame, experiment: Experiment) -> list[str]:
    sizes = experiment.settings.sizes
    paper = published.table3()
    pub = {m: paper[paper.method == m].set_index("n_points") for m in ("SVD", "DQ")}
    sizes = [n for n in sizes if n in pub["DQ"].index]
    ours = {name: sd[sd.estimator == name].set_index("n_points").loc[sizes] for name in ("arun-svd", "dq")}
    columns = [f"sd_{p}" for p in "xyz"]
    published_ratio = (pub["SVD"].loc[sizes, columns] / pub["DQ"].loc[sizes, columns]).values
    ratio = (ours["arun-svd"][columns] / ours["dq"][columns]).values
    # The SVD/DQ ratio of one set of estimates: equal answers give 1 to rounding; an advantage of DQ needs > 1 by
    # more than the sampling spread of either column (their intervals).
    intervals_apart = (ours["arun-svd"][[f"{c}_low" for c in columns]].values
                       > ours["dq"][[f"{c}_high" for c in columns]].values)  # fmt: skip
    low, high = published_ratio.min(), published_ratio.max()
    summary = f"the published SVD/DQ ratio of the translation sd is {low:.2f}-{high:.2f}"
    regenerated = (f"{ratio.min():.2f} in every cell" if f"{ratio.min():.2f}" == f"{ratio.max():.2f}"
                   else f"{ratio.min():.2f}-{ratio.max():.2f}")  # fmt: skip
    if not intervals_apart.any():
        return [
            f"- **The paper's translation advantage for DQ does not reproduce:** {summary}; regenerated it is "
            f"{regenerated}, and in no cell is `arun-svd`'s interval above `dq`'s. What could have produced the "
            "published SVD column is tested below (historical SVD variants)."
        ]
    return [
        f"- **DQ's translation advantage reproduces in {int(intervals_apart.sum())} of {intervals_apart.size} "
        f"cells:** {summary}; regenerated {regenerated}."
    ]


def _prediction(sd: pd.DataFrame, shown: str) -> list[str]:
    rows = sd[sd.estimator == shown]
    inside, cells = 0, 0
    worst = 0.0
    for p in PARAMETERS:
        inside += int(((rows[f"predicted_sd_{p}"] >= rows[f"sd_{p}_low"])
                       & (rows[f"predicted_sd_{p}"] <= rows[f"sd_{p}_high"])).sum())  # fmt: skip
        cells += len(rows)
        worst = max(worst, float((rows[f"sd_{p}"] / rows[f"predicted_sd_{p}"] - 1).abs().max()))
    holds = inside >= 0.9 * cells  # a 95% interval misses the truth in about 1 cell of 20 by chance
    return [
        f"- **The first-order prediction {'holds' if holds else 'does not hold'}:** it lies inside the regenerated "
        f"95% interval in {inside} of {cells} cells (the largest departure is {worst:.0%})"
        + (
            ", so the regenerated spread is what the noise model implies: the protocol is run as stated."
            if holds
            else "; the protocol's noise model or its implementation is in question."
        )
    ]


def _infeasible(limits: pd.DataFrame) -> list[str]:
    impossible = limits[limits.probability_at_most < NOT_ATTAINABLE]
    unlikely = limits[(limits.probability_at_most >= NOT_ATTAINABLE) & (limits.probability_at_most < UNLIKELY)]

    def listing(frame: pd.DataFrame) -> str:
        return "; ".join(
            f"{r.method} N = {r.n_points} {LABELS[r.parameter]} {number(r.published)} (limit {number(r.limit)}, "
            f"P = {r.probability_at_most:.2g})"
            for r in frame.itertuples()
        )

    if impossible.empty and unlikely.empty:
        return ["- **Every published value is attainable** under the stated protocol by some geometry and origin."]
    lines = []
    if len(impossible):
        lines.append(
            f"- **{_count(len(impossible), 'published value')} no geometry or origin can produce** under the stated "
            f"protocol (sigma 0.5 on every coordinate, points in the Feeder's box, the aggregation as stated): "
            f"{listing(impossible)}. {'Each is' if len(impossible) > 1 else 'It is'} below the first-order limit "
            "(translation sigma / sqrt(N) at the best "
            "origin; theta at the largest inertia the box allows), and the stated aggregation reaches it with "
            "that probability even with every point set at the limit. An unbiased estimator cannot beat the "
            "limit; such a cell needs less noise, more draws or another aggregation (tested below)."
        )
    if len(unlikely):
        lines.append(f"- **Unlikely under the protocol** (P < {UNLIKELY:g} at the limit): {listing(unlikely)}.")
    return lines


def _count(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _rotation(sd: pd.DataFrame, shown: str, experiment: Experiment) -> list[str]:
    paper = published.table3()
    pub = paper[paper.method == "DQ"].set_index("n_points")
    rows = sd[sd.estimator == shown].set_index("n_points")
    sizes = [n for n in experiment.settings.sizes if n in pub.index]
    low, high = rows.sd_theta_deg_low, rows.sd_theta_deg_high
    inside = [n for n in sizes if low[n] <= pub.loc[n, "sd_theta_deg"] <= high[n]]
    verdict = (
        "inside the regenerated 95% interval at every N"
        if len(inside) == len(sizes)
        else f"inside the regenerated 95% interval at N = {', '.join(map(str, inside))} only"
        if inside
        else "outside the regenerated 95% interval at every N"
    )
    lines = [
        f"- **Rotation:** the paper reports the same theta sd for both methods, as found here; the published "
        f"value is {verdict}."
    ]
    if {10, 30} <= set(sizes):
        published_ratio = pub.loc[10, "sd_theta_deg"] / pub.loc[30, "sd_theta_deg"]
        ours = rows.loc[10, "sd_theta_deg"] / rows.loc[30, "sd_theta_deg"]
        predicted = rows.loc[10, "predicted_sd_theta_deg"] / rows.loc[30, "predicted_sd_theta_deg"]
        agrees = abs(np.log(published_ratio / predicted)) < abs(np.log(published_ratio / np.sqrt(29 / 9)))
        lines.append(
            f"- **theta's scaling with N:** from N = 10 to 30 the published theta sd falls by {published_ratio:.2f}x; "
            f"regenerated by {ours:.2f}x, and the first-order prediction for these point sets by {predicted:.2f}x, "
            f"close to sqrt((30 - 1) / (10 - 1)) = {np.sqrt(29 / 9):.2f}, the ratio of the expected inertia of sets "
            "drawn without replacement from any fixed vertex set. "
            + (
                "The published ratio is closer to the prediction than to that rule."
                if agrees
                else "The published ratio is far from both; the sensitivity study below asks whether "
                "any geometry gives it."
            )
        )
    return lines


def figure(ctx, experiment: Experiment) -> plt.Figure:
    """Standard deviation against N (log-log), one panel per parameter: the regenerated values with intervals,
    the first-order prediction and the limit as lines, the published SVD and DQ values as markers."""
    sd = ctx.csv(experiment.outputs["sd"].file)
    limits = ctx.csv(experiment.outputs["limits"].file)
    shown = REGENERATED if REGENERATED in set(sd.estimator) else sorted(sd.estimator)[0]
    rows = sd[sd.estimator == shown].sort_values("n_points")
    paper = published.table3()
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6))
    for ax, p in zip(axes, PARAMETERS, strict=True):
        n = rows.n_points.values
        value = rows[f"sd_{p}"].values
        error = [value - rows[f"sd_{p}_low"].values, rows[f"sd_{p}_high"].values - value]
        ax.errorbar(n, value, yerr=error, fmt="o", color="C0", capsize=3, label=f"{shown} (95% interval)")
        ax.plot(n, rows[f"predicted_sd_{p}"], color="C0", lw=1, label="first order, same point sets")
        limit = limits[(limits.parameter == p) & (limits.method == "DQ")].sort_values("n_points")
        ax.plot(limit.n_points, limit.limit, color="k", ls="--", lw=1, label="limit: any geometry, origin")
        for method, marker, color in (("SVD", "s", "C3"), ("DQ", "^", "C2")):
            pub = paper[paper.method == method]
            ax.plot(pub.n_points, pub[f"sd_{p}"], marker=marker, ls="none", color=color, label=f"published {method}")
        ax.set(xscale="log", yscale="log", xlabel="N (points)", title=LABELS[p])
        ax.set_xticks(n, [str(v) for v in n])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("standard deviation")
    axes[0].legend(fontsize=7)
    fig.suptitle("Table 3 regenerated against the first-order prediction, the protocol's limit and the paper")
    fig.tight_layout()
    return fig


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    return []
