"""The report section and figure of a mixed (points and directions) experiment, from the result files.

Every verdict is computed from the tables with its condition here: whether directions help, joint against
separate at the likelihood weight and at the smallest weight, whether the other joint solvers give dq's answer,
which draws were refused, and how the measured medians compare with the first-order (sandwich) prediction.
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...first_order.verdicts import CHANCE, departing, inside_counts
from ...markdown import g
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...stats import SAME_TO_ROUNDING_DEG
from . import MixedStudy

JOINT, SEPARATE = "dq", "faugeras-hebert"
GAIN, AGAINST, SAME_COST = "directions against points only", "joint against separate", "same cost, another solver"

CELL = ["n_points", "n_directions"]


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """The paper's own setting: points and directions, joint against separate, over the direction weight."""
    settings = experiment.settings
    study = settings.mixed_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    likelihood = MixedStudy.likelihood_weight(settings.noise.sigma, study.direction_sigma)
    at = min(study.direction_weights, key=lambda w: abs(np.log(w / likelihood)))
    smallest = min(study.direction_weights)
    alpha = 1 - study.confidence
    lines = [
        f"## Points and directions: the paper's own claim (`{experiment.name}`)",
        "",
        f"![Points and directions]({ctx.link(experiment.figure)})",
        "",
        f"Feeder vertices with Table 3's motion and point noise (sigma {settings.noise.sigma:g}), plus face "
        f"normals and edge directions with noise {study.direction_sigma:g} per component; {study.trials} draws "
        f"per cell; point weight b = 1, direction weight a swept. The cost E is the negative log-likelihood at "
        f"a = sigma_p^2 / sigma_d^2 = {likelihood:g}; the table uses the swept weight nearest to it, {at:g}. "
        f"Paired comparisons give the median paired difference with its distribution-free {study.confidence:.0%} "
        f"interval and the Wilcoxon signed-rank p-value, on the draws both sides returned. First order (in "
        f"brackets) is the covariance of each draw's own problem at that weighting (`estimators.covariance`, the "
        f"sandwich form away from the likelihood weight), {study.prediction_draws:,} Gaussian draws per cell. "
        "Medians in degrees and units:",
        "",
        markdown_table(_table(errors, at)),
        "",
    ]
    verdicts = [
        _gain_verdict(paired, at, alpha),
        f"{_joint_verdict(paired, at, alpha)} {_small_weight_verdict(paired, smallest)}".strip(),
        _same_cost_verdict(paired),
        _refusal_verdict(errors, paired),
        _first_order_verdict(errors, study.confidence, likelihood),
    ]
    lines += [f"- {verdict}" for verdict in verdicts if verdict]  # a verdict on estimators that did not run is ""
    lines += [""]
    return "\n".join(lines)


def _measured(rows: pd.DataFrame, weight: float, column: str) -> str:
    """'measured (first order)' at one weight, or '-' where the weight was not run."""
    if weight not in rows.index:
        return "-"
    value, predicted = rows.loc[weight, column], rows.loc[weight, f"predicted_{column}"]
    return g(value) if pd.isna(predicted) else f"{g(value)} ({g(predicted)})"


SHOWN = ((JOINT, "points"), (JOINT, "both"), (SEPARATE, "both"))  # the table's three solves per metric


def _rows_of(cell: pd.DataFrame, name: str, features: str) -> pd.DataFrame:
    return cell[(cell.features == features) & (cell.estimator == name)].set_index("direction_weight")


def _table(errors: pd.DataFrame, at: float) -> pd.DataFrame:
    rows = []
    for (n, m), cell in errors.groupby(CELL):
        of = {(name, features): _rows_of(cell, name, features) for name, features in SHOWN}
        measured = [
            _measured(of[name, features], 0.0 if features == "points" else at, column)
            for column in ("median_rotation_deg", "median_translation")
            for name, features in SHOWN
        ]
        both = of[JOINT, "both"]
        best = f"{g(both.median_rotation_deg.idxmin())} ({g(both.predicted_median_rotation_deg.idxmin())})"
        rows.append([n, m, *measured, best])
    columns = [
        "points",
        "directions",
        "rotation: dq points only",
        f"dq joint (a = {at:g})",
        "faugeras-hebert",
        "translation: dq points only",
        "dq joint",
        "faugeras-hebert",
        "weight with the lowest rotation error (first order)",
    ]
    table = pd.DataFrame(rows, columns=columns)
    return table if (errors.estimator == SEPARATE).any() else table.loc[:, table.columns != SEPARATE]


@dataclass(frozen=True)
class Outcome:
    """One comparison and metric over the cells at one weight: mine minus the other's."""

    better: int  # cells whose interval lies below zero
    worse: int  # above zero
    cells: int
    text: str


def _span(values: pd.Series) -> str:
    low, high = f"{values.min():.2f}", f"{values.max():.2f}"
    return low if low == high else f"{low}-{high}"


def _compare(part: pd.DataFrame, alpha: float) -> Outcome:
    better, worse = part[part.ci_high < 0], part[part.ci_low > 0]
    ratios = part["median"] / part.other_median
    text = (
        f"{len(better)} of {len(part)} cells better (interval below zero; Wilcoxon p < {alpha:g} in "
        f"{int((better.wilcoxon_p < alpha).sum())} of them), {len(worse)} worse; median error "
        f"{_span(ratios)} times the other's"
    )
    return Outcome(len(better), len(worse), len(part), text)


def _verdict(paired: pd.DataFrame, comparison: str, weight: float, alpha: float, heads: tuple[str, str, str]) -> str:
    """The comparison at one weight in rotation and translation, headed by heads[0] (heads[1]) only when every
    cell of both metrics is better (worse), else by heads[2]."""
    part = paired[(paired.comparison == comparison) & (paired.direction_weight == weight)]
    if not len(part):  # a side of the comparison did not run
        return ""
    rotation, translation = (_compare(part[part.metric == metric], alpha) for metric in ("rotation_deg", "translation"))
    if all(o.cells and o.better == o.cells for o in (rotation, translation)):
        head = heads[0]
    elif all(o.cells and o.worse == o.cells for o in (rotation, translation)):
        head = heads[1]
    else:
        head = heads[2]
    return f"**{head}** at a = {weight:g}: rotation {rotation.text}; translation {translation.text}."


def _gain_verdict(paired: pd.DataFrame, at: float, alpha: float) -> str:
    heads = (
        "Directions improve DQ over points alone in every cell",
        "Directions make DQ worse than points alone in every cell",
        "Directions against points alone, for DQ",
    )
    return _verdict(paired, GAIN, at, alpha, heads)


def _joint_verdict(paired: pd.DataFrame, at: float, alpha: float) -> str:
    heads = (
        "DQ's joint solve beats the Faugeras-Hebert separate solve in every cell",
        "The Faugeras-Hebert separate solve beats DQ's joint solve in every cell",
        "DQ's joint solve against the Faugeras-Hebert separate solve",
    )
    return _verdict(paired, AGAINST, at, alpha, heads)


def _small_weight_verdict(paired: pd.DataFrame, weight: float) -> str:
    """At the smallest weight: is the joint solve still points alone, and does the separate solve beat it?"""
    rotation = paired[(paired.direction_weight == weight) & (paired.metric == "rotation_deg")]
    gain, against = rotation[rotation.comparison == GAIN], rotation[rotation.comparison == AGAINST]
    if not len(gain) or not len(against):
        return ""
    change = (gain["median"] / gain.other_median - 1).abs().max()
    separate_better = int((against.ci_low > 0).sum())
    text = (
        f"At the smallest weight, a = {weight:g}, the joint solve's median rotation is within {change:.1g} "
        "(relative) of points alone"
    )
    if separate_better:
        return (
            f"{text}, and the separate solve, which takes its rotation from the directions whatever their weight, "
            f"is better in {separate_better} of {len(against)} cells: the weight is what makes the joint solve pay."
        )
    return f"{text}; the separate solve is better in none of its {len(against)} cells."


def _same_cost_verdict(paired: pd.DataFrame) -> str:
    """Do the other solvers of the joint cost give dq's estimates, draw by draw?"""
    part = paired[(paired.comparison == SAME_COST) & (paired.metric == "rotation_deg")]
    if not len(part):  # no other solver of the joint cost ran beside `dq`
        return ""
    names = ", ".join(f"`{n}`" for n in sorted(part.estimator.unique()))
    agreeing = part[part.same_to_rounding == part.trials]
    if len(agreeing) == len(part):
        return (
            f"**Every other solver of the joint cost ({names}) gives `dq`'s estimate to rounding** "
            f"({SAME_TO_ROUNDING_DEG:g} deg) on every draw both returned, in all {len(part)} comparisons (solver, "
            "cell, weight): the joint formulation, not the dual-quaternion algebra, is what helps."
        )
    off = part[part.same_to_rounding < part.trials]
    where = sorted(
        {
            f"`{r.estimator}` at N = {r.n_points}, M = {r.n_directions}, a = {r.direction_weight:g} "
            f"({r.trials - r.same_to_rounding} of {r.trials} draws)"
            for r in off.itertuples()
        }
    )
    return (
        f"The other solvers of the joint cost ({names}) give `dq`'s estimate to rounding on every draw in "
        f"{len(agreeing)} of {len(part)} comparisons (solver, cell, weight); they differ at {'; '.join(where)}."
    )


def _refusal_verdict(errors: pd.DataFrame, paired: pd.DataFrame) -> str:
    """How many draws each estimator refused, with points alone and with directions, and what the pairs left out."""
    refused = errors.groupby(["estimator", "features"]).agg(failed=("failed", "sum"), trials=("trials", "sum"))
    refused = refused[refused.failed > 0].reset_index()
    excluded = int(paired[paired.metric == "rotation_deg"].excluded.sum())
    if not len(refused):
        return "**No estimator refused a draw**; every paired comparison uses every draw."
    kinds = sorted({k.split(" x ")[0] for f in errors.failures.dropna() for k in f.split("; ")})
    features = {"points": "points alone", "both": "with directions"}
    parts = [
        f"`{name}` " + " and ".join(f"{r.failed} of {r.trials} {features[r.features]}" for r in rows.itertuples())
        for name, rows in refused.groupby("estimator")
    ]
    return (
        f"**Refused draws** ({', '.join(kinds)}): {'; '.join(parts)}; every other estimator none. A paired "
        f"comparison leaves out each draw either side refused: {excluded} draw{'' if excluded == 1 else 's'} over all "
        "rotation comparisons (`excluded` in the paired table); each median and its interval is over the draws "
        "that estimator returned."
    )


def _first_order_verdict(errors: pd.DataFrame, confidence: float, likelihood: float) -> str:
    """DQ's measured medians, points alone and joint at every weight, against first order; where it departs;
    who has no prediction; and where first order puts the best weight."""
    mine = errors[(errors.estimator == JOINT) & errors.predicted_median_rotation_deg.notna()]
    if not len(mine):  # `dq` did not run
        return ""
    counts = inside_counts(mine)
    ratio = mine.median_rotation_deg / mine.predicted_median_rotation_deg
    text = (
        f"**First order against measured:** for `{JOINT}` (points alone and every weight), the first-order median "
        f"lies inside the measured median's {confidence:.0%} interval in {counts['rotation']} of {len(mine)} rows "
        f"for rotation and {counts['translation']} for translation (the rows of one cell share its draws, so a "
        f"cell's miss repeats over the weights); measured over predicted median rotation {_span(ratio)}, "
        f"translation {_span(mine.median_translation / mine.predicted_median_translation)}."
    )
    found = departing(mine, "direction_weight", confidence)
    departs = [
        f"{'points alone' if weight == 0 else f'a = {weight:g}'} ({outside} of {cells} cells outside)"
        for weight, (outside, cells) in (found or {}).items()
    ]
    if found is None:
        text += " Too few cells per weight to tell a departure from chance."
    elif departs:
        text += f" It departs at {', '.join(departs)}, more than chance allows: first order does not hold there."
    else:
        text += (
            f" No weight has more cells outside than chance allows (at {CHANCE:.0%} over all weights): first order "
            "holds at every weighting."
        )
    return text + _unpredicted(errors) + _best_weight(errors, likelihood)


def _unpredicted(errors: pd.DataFrame) -> str:
    both = errors[errors.features == "both"]
    missing = sorted(n for n, rows in both.groupby("estimator") if rows.predicted_median_rotation_deg.isna().all())
    if not missing:
        return ""
    return (
        f" No first-order prediction for {', '.join(f'`{n}`' for n in missing)} with directions: the prediction is "
        "the joint cost's, and a separate solve is not its minimiser (`joint_optimum` in the registry)."
    )


def _best_weight(errors: pd.DataFrame, likelihood: float) -> str:
    """In how many cells the lowest median rotation error, measured and first order, is at the likelihood weight."""
    both = errors[(errors.features == "both") & (errors.estimator == JOINT)]
    cells = both.groupby(CELL)
    measured = cells.apply(lambda c: c.direction_weight[c.median_rotation_deg.idxmin()], include_groups=False)
    predicted = cells.apply(
        lambda c: c.direction_weight[c.predicted_median_rotation_deg.idxmin()], include_groups=False
    )
    nearest = min(both.direction_weight.unique(), key=lambda w: abs(np.log(w / likelihood)))
    return (
        f" The lowest median rotation error is at a = {nearest:g}, the swept weight nearest the likelihood's, in "
        f"{int((predicted == nearest).sum())} of {len(predicted)} cells by first order and "
        f"{int((measured == nearest).sum())} measured."
    )


def draw(table: pd.DataFrame, likelihood: float, confidence: float) -> plt.Figure:
    """Median errors against the direction weight for the middle cell, each with its distribution-free interval:
    dq joint with its first-order prediction, the separate solve, the other joint solvers as crosses, dq points
    only as a horizontal band; the likelihood weight a vertical line."""
    n = sorted(table.n_points.unique())[len(table.n_points.unique()) // 2]
    m = sorted(table.n_directions.unique())[len(table.n_directions.unique()) // 2]
    cell = table[(table.n_points == n) & (table.n_directions == m)]
    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, statistic, unit, label in (
        (axes[0], "rotation", "_deg", "median rotation error (deg)"),
        (axes[1], "translation", "", "median translation error (units)"),
    ):
        columns = [f"median_{statistic}{unit}", f"median_{statistic}_low{unit}", f"median_{statistic}_high{unit}"]
        both = cell[cell.features == "both"]
        for i, name in enumerate((JOINT, SEPARATE)):
            rows = both[both.estimator == name].sort_values("direction_weight")
            median, low, high = (rows[c] for c in columns)
            shifted = rows.direction_weight * 10 ** (0.06 * i)  # side by side, so that the bars do not overlap
            ax.errorbar(
                shifted,
                median,
                yerr=[median - low, high - median],
                fmt="o-",
                ms=3,
                lw=1,
                capsize=2,
                color=f"C{i}",
                label=f"{name}, measured",
            )
            predicted = rows[f"predicted_median_{statistic}{unit}"]
            if predicted.notna().any():
                ax.plot(rows.direction_weight, predicted, ls="--", lw=1, color=f"C{i}", label=f"{name}, first order")
        others = both[~both.estimator.isin([JOINT, SEPARATE])]
        if len(others):
            ax.plot(
                others.direction_weight,
                others[columns[0]],
                "x",
                ms=5,
                color="0.4",
                label="other joint solvers, measured",
            )
        points = cell[(cell.features == "points") & (cell.estimator == JOINT)]
        if len(points):
            row = points.iloc[0]
            ax.axhspan(row[columns[1]], row[columns[2]], color="0.88", zorder=0, label=f"{JOINT}, points only")
            ax.axhline(row[columns[0]], color="k", lw=1)
            ax.axhline(
                row[f"predicted_median_{statistic}{unit}"],
                color="k",
                lw=1,
                ls=":",
                label=f"{JOINT}, points only, first order",
            )
        ax.axvline(likelihood, color="C3", lw=1, ls="-.", label=f"likelihood weight {likelihood:g}")
        ax.set(xscale="log", yscale="log", xlabel="direction weight a (point weight b = 1)", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=6.5)
    figure.suptitle(
        f"Points and directions: {n} Feeder vertices and {m} directions per problem (bars: the "
        f"medians' {confidence:.0%} intervals)"
    )
    return fit(figure)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    settings = experiment.settings
    likelihood = MixedStudy.likelihood_weight(settings.noise.sigma, settings.mixed_study.direction_sigma)
    return draw(ctx.csv(experiment.outputs["errors"].file), likelihood, settings.mixed_study.confidence)


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    """The use the data support at the likelihood weight: the joint solve when it beats both alternatives in every
    cell, in rotation."""
    settings = experiment.settings
    study = settings.mixed_study
    paired = ctx.csv(experiment.outputs["paired"].file)
    likelihood = MixedStudy.likelihood_weight(settings.noise.sigma, study.direction_sigma)
    at = min(study.direction_weights, key=lambda w: abs(np.log(w / likelihood)))
    rotation = paired[(paired.direction_weight == at) & (paired.metric == "rotation_deg")]
    gain, against = (rotation[rotation.comparison == c] for c in (GAIN, AGAINST))
    if not len(gain):  # `dq` did not run: nothing to say about the joint solve
        return []
    evidence = f"`{experiment.name}` at a = {at:g}: better than points alone in {int((gain.ci_high < 0).sum())} of "
    evidence += f"{len(gain)} cells"
    if len(against):  # the separate solve ran
        evidence += f", than the separate solve in {int((against.ci_high < 0).sum())} of {len(against)}"
    if len(gain) and (gain.ci_high < 0).all() and len(against) and (against.ci_high < 0).all():
        return [["points and directions", "`dq` or any joint estimator, with a = sigma_p^2 / sigma_d^2", evidence]]
    return [["points and directions", "no single choice: see the section", evidence]]
