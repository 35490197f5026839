"""The report section and figure of a mixed (points and directions) experiment, from the result files."""

import numpy as np
import pandas as pd

from ...config import Experiment
from ...figures import plt
from ...markdown import g
from ...markdown import table as markdown_table
from . import MixedStudy


def section(ctx, experiment: Experiment) -> str:
    """The paper's own setting: points and directions, joint against separate, over the direction weight."""
    settings = experiment.settings
    study = settings.mixed_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    likelihood = MixedStudy.likelihood_weight(settings.noise.sigma, study.direction_sigma)
    at = min(study.direction_weights, key=lambda w: abs(np.log(w / likelihood)))
    rows = []
    for (n, m), cell in errors.groupby(["n_points", "n_directions"]):
        both = cell[(cell.features == "both") & (cell.estimator == "dq")].set_index("direction_weight")
        points = cell[(cell.features == "points") & (cell.estimator == "dq")].iloc[0]
        separate = cell[(cell.features == "both") & (cell.estimator == "faugeras-hebert")].set_index("direction_weight")
        best_weight = both.median_rotation_deg.idxmin()
        rows.append(
            [
                n,
                m,
                g(points.median_rotation_deg),
                g(both.loc[at, "median_rotation_deg"]),
                g(separate.loc[at, "median_rotation_deg"]) if at in separate.index else "-",
                g(points.median_translation),
                g(both.loc[at, "median_translation"]),
                g(separate.loc[at, "median_translation"]) if at in separate.index else "-",
                g(best_weight),
            ]
        )
    table = pd.DataFrame(
        rows,
        columns=[
            "points",
            "directions",
            "rotation: dq points only",
            f"dq joint (a = {at:g})",
            "faugeras-hebert",
            "translation: dq points only",
            "dq joint",
            "faugeras-hebert",
            "weight with the lowest rotation error",
        ],
    )
    at_weight = paired[paired.direction_weight == at]

    def verdict(comparison: str, metric: str) -> str:
        part = at_weight[(at_weight.comparison == comparison) & (at_weight.metric == metric)]
        better = part[part.ci_high < 0]
        worse = part[part.ci_low > 0]
        ratios = part["median"] / part.other_median
        return (
            f"{len(better)} of {len(part)} cells better (interval below zero), {len(worse)} worse; median "
            f"error {ratios.min():.2f}-{ratios.max():.2f} times the other's"
        )

    joint = [n for n in errors[errors.features == "both"].estimator.unique() if n != "faugeras-hebert"]
    agree = errors[(errors.features == "both") & errors.estimator.isin(joint)]
    spread = agree.groupby(["n_points", "n_directions", "direction_weight"]).median_rotation_deg.agg(np.ptp).max()
    lines = [
        f"## Points and directions: the paper's own claim (`{experiment.name}`)",
        "",
        f"![Points and directions]({ctx.link(experiment.figure)})",
        "",
        f"Feeder vertices with Table 3's motion and point noise (sigma {settings.noise.sigma:g}), plus face "
        f"normals and edge directions with noise {study.direction_sigma:g} per component; {study.trials} draws "
        f"per cell; point weight b = 1, direction weight a swept. The cost E is the negative log-likelihood at "
        f"a = sigma_p^2 / sigma_d^2 = {likelihood:g}; the table uses the swept weight nearest to it, {at:g}. "
        "Medians in degrees and units:",
        "",
        markdown_table(table),
        "",
        f"- **Directions improve DQ over points alone** at a = {at:g}: rotation "
        f"{verdict('directions against points only', 'rotation_deg')}; translation "
        f"{verdict('directions against points only', 'translation')}.",
        f"- **DQ's joint solve against the Faugeras-Hebert separate solve** at a = {at:g}: rotation "
        f"{verdict('joint against separate', 'rotation_deg')}; translation "
        f"{verdict('joint against separate', 'translation')}. With much smaller direction weights the joint "
        "solve is close to points alone, and the separate solve, which takes its rotation from the directions "
        "whatever their weight, can be better: the weight is what makes the joint solve pay.",
        f"- Every estimator that minimises the joint cost ({', '.join(f'`{n}`' for n in sorted(joint))}) gives "
        f"the same medians to {spread:.1g} deg: the joint formulation, not the dual-quaternion algebra, is what "
        "helps.",
        "",
    ]
    return "\n".join(lines)


def draw(table: pd.DataFrame) -> plt.Figure:
    """Median errors against the direction weight for the middle cell, with points only as dashed lines."""
    n = sorted(table.n_points.unique())[len(table.n_points.unique()) // 2]
    m = sorted(table.n_directions.unique())[len(table.n_directions.unique()) // 2]
    cell = table[(table.n_points == n) & (table.n_directions == m)]
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, column, label in ((axes[0], "median_rotation_deg", "median rotation error (deg)"),
                              (axes[1], "median_translation", "median translation error (units)")):  # fmt: skip
        both = cell[cell.features == "both"]
        for i, (name, rows) in enumerate(both.groupby("estimator", sort=True)):
            ax.plot(rows.direction_weight, rows[column], marker="o", ms=3, lw=1, color=f"C{i}", label=name)
        points_only = cell[(cell.features == "points") & (cell.estimator == "dq")][column]
        if len(points_only):
            ax.axhline(points_only.iloc[0], color="k", ls="--", lw=1, label="dq, points only")
        ax.set(xscale="log", yscale="log", xlabel="direction weight a (point weight b = 1)", ylabel=label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    figure.suptitle(f"Points and directions: {n} Feeder vertices and {m} directions per problem")
    figure.tight_layout()
    return figure


def figure(ctx, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["errors"].file))


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    return [["points and directions", "`dq` or any joint estimator, with a = sigma_p^2 / sigma_d^2",
             f"see `{experiment.name}`: the joint solve against points alone and the separate solve"]]  # fmt: skip
