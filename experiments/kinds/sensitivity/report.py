"""The report section of a geometry-sensitivity experiment: which published Table 3 features each variant of the
stand-in reproduces, and which none does, computed from the result files."""

import pandas as pd

from ...experiment import Experiment
from ...markdown import number
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...table3.statistics import CONFIDENCE
from ...table3.wording import LABELS

GROUPED = ("random", "surface")  # many shapes each: one row per group, with ranges


def section(ctx: ReportContext, experiment: Experiment) -> str:
    settings = experiment.settings
    study = settings.sensitivity
    features = ctx.csv(experiment.outputs["features"].file)
    levels = ctx.csv(experiment.outputs["levels"].file)
    lines = [
        f"## Sensitivity of Table 3 to the stand-in (`{experiment.name}`)",
        "",
        f"The Feeder's shape and model origin are not published, so each variant below replaces the stand-in and "
        f"gets the distribution of the Table 3 aggregate from {study.replications} simulated protocol runs: random "
        f"sets of N distinct vertices, each set's first-order sd (`estimators.covariance`; the Table 3 section "
        f"shows it matches the Monte Carlo), times the chi distribution of a sample sd over "
        f"{settings.trials.noise_draws} draws, averaged over {settings.trials.point_sets} sets. A published "
        f"{study.published_method} feature is reproduced when the published value lies in the variant's central "
        f"{CONFIDENCE:.0%} range: each level (value per cell), theta's fall from N = 10 to 30, and the order of "
        "x, y, z (by the variant's expected values) at each N.",
        "",
        markdown_table(_summary_table(features)),
        "",
        "### What the geometry can and cannot explain",
        "",
        *verdicts(features, levels),
        "",
    ]
    return "\n".join(lines) + "\n"


def _span(values: pd.Series, digits: int = 0) -> str:
    low, high = values.min(), values.max()
    return f"{low:.{digits}f}" if low == high else f"{low:.{digits}f}-{high:.{digits}f}"


def _summary_table(features: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for group, frame in features.groupby("group", sort=False):
        if group in GROUPED:
            rows.append(
                [
                    f"{len(frame)} shapes: {frame.variant.iloc[0].rsplit(',', 1)[0]}",
                    f"{_span(frame.levels_reproduced)} of {frame.cells.iloc[0]}",
                    f"{_span(frame.theta_ratio, 2)} (95% ranges {frame.theta_ratio_low.min():.2f}-"
                    f"{frame.theta_ratio_high.max():.2f})",
                    f"{int(frame.scaling_reproduced.sum())} of {len(frame)}",
                    f"{_span(frame.orderings_reproduced)} of {frame.sizes.iloc[0]}",
                ]
            )
            continue
        for r in frame.itertuples():
            ratio = f"{r.theta_ratio:.2f} ({r.theta_ratio_low:.2f}-{r.theta_ratio_high:.2f})"
            scaling = "yes" if r.scaling_reproduced else "no"
            rows.append(
                [
                    r.variant,
                    f"{r.levels_reproduced} of {r.cells}",
                    ratio,
                    scaling,
                    f"{r.orderings_reproduced} of {r.sizes}",
                ]
            )
    scaling = f"theta N=10/N=30 (published {features.published_theta_ratio.iloc[0]:.2f})"
    return pd.DataFrame(rows, columns=["variant", "levels in range", scaling, "N-scaling", "x, y, z order"])


def verdicts(features: pd.DataFrame, levels: pd.DataFrame) -> list[str]:
    """For each published feature, how many variants reproduce it; and the origin's effect on the levels."""
    total = len(features)
    checks = {
        "every level": features.levels_reproduced == features.cells,
        "theta's fall from N = 10 to 30": features.scaling_reproduced.astype(bool),
        "the order of x, y, z at every N": features.orderings_reproduced == features.sizes,
    }
    lines = []
    for feature, reproduced in checks.items():
        count = int(reproduced.sum())
        if count == 0:
            lines.append(f"- **No geometry tried reproduces {feature}** (0 of {total} variants).")
        else:
            which = ", ".join(features.variant[reproduced].head(3))
            lines.append(f"- {feature.capitalize()} is reproduced by {count} of {total} variants (e.g. {which}).")
    best = features.sort_values("levels_reproduced", ascending=False).iloc[0]
    lines.append(f"- The most levels in range: {best.levels_reproduced} of {best.cells} ({best.variant}).")
    never = _never_consistent(levels)
    if len(never):
        lines.append(
            "- Published cells outside every variant's range: "
            + "; ".join(
                f"N = {r.n_points} {LABELS[r.parameter]} {number(r.published)} (lowest expected {number(r.lowest)})"
                for r in never.itertuples()
            )
            + "."
        )
    origin = levels[levels.group.isin(["stand-in", "origin"]) & levels.parameter.isin(["x", "y", "z"])]
    if len(origin):
        n = sorted(origin.n_points.unique())[len(origin.n_points.unique()) // 2]
        at = origin[origin.n_points == n]
        lowest = at.loc[at.expected.idxmin()]
        lines.append(
            f"- **The origin moves the translation levels:** at N = {n} the expected translation sd ranges over "
            f"{number(at.expected.min())}-{number(at.expected.max())} across the origins tried, lowest "
            f"{lowest.variant.removeprefix('origin at ')} ({lowest.parameter}); theta does not depend on it."
        )
    return lines


def _never_consistent(levels: pd.DataFrame) -> pd.DataFrame:
    keys = ["n_points", "parameter", "published"]
    grouped = levels.groupby(keys, sort=False).agg(any_consistent=("consistent", "any"), lowest=("expected", "min"))
    return grouped[~grouped.any_consistent].reset_index()


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    return []
