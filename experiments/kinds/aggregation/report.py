"""The report section of an aggregation experiment: which reading of the paper's aggregation makes its published
column likely, with every sentence computed from the result files."""

import pandas as pd

from ...config import Experiment
from ...markdown import number
from ...markdown import table as markdown_table
from ..montecarlo.report import LABELS
from ..montecarlo.statistics import CONFIDENCE

DESCRIPTIONS = {
    "single-set": "one point set's sd over its draws",
    "mean-of-set-sd": "the mean over the sets of each set's sd (this suite's Table 3)",
    "pooled-sd": "the sd of all sets x draws together",
    "rms-of-set-sd": "the root mean square of the sets' sds",
    "median-of-set-sd": "the median of the sets' sds",
}


def section(ctx, experiment: Experiment) -> str:
    settings = experiment.settings
    study, trials = settings.aggregation_study, settings.trials
    cells = ctx.csv(experiment.outputs["aggregates"].file)
    columns = ctx.csv(experiment.outputs["columns"].file)
    alpha = 1 - CONFIDENCE
    floor = 1 / (study.replications + 1)
    table = pd.DataFrame({
        "hypothesis": [f"`{h}`: {DESCRIPTIONS.get(h, h)}" for h in columns.hypothesis],
        f"cells with p >= {alpha:g}": [f"{c} of {n}" for c, n in zip(columns.consistent_cells, columns.cells,
                                                                       strict=True)],
        "smallest cell p": [_p(p, 2 * floor) for p in columns.smallest_p],
        "column distance (rms sd of log)": [f"{z:.1f}" for z in columns.column_distance],
        "whole-column p": [_p(p, floor) for p in columns.column_p],
    })  # fmt: skip
    lines = [
        f"## Aggregation hypotheses (`{experiment.name}`)",
        "",
        f"How likely is the published {study.published_method} column under each reading of the paper's "
        "aggregation, of which it says only that each set's draws give the standard deviations? The Table 3 "
        "protocol (Feeder stand-in, "
        f"{trials.point_sets} sets x {trials.noise_draws} draws) is replicated {study.replications} times per N "
        f"with `{study.estimator}`; each hypothesis aggregates every replication, and each published cell gets the "
        "two-sided Monte Carlo p-value of its place in that distribution. The whole-column p compares the "
        "published column's distance from the replications (the root mean square over its cells of the distance "
        "from the cell's mean, in standard deviations of the log-aggregate) with the same distance of every "
        f"replication; the smallest p {study.replications} replications can show is {floor:.2g} ({2 * floor:.2g} "
        "for one cell, two-sided).",
        "",
        markdown_table(table),
        "",
        *verdicts(cells, columns, experiment),
        "",
        "Per cell, the hypotheses' central 95% range against the published value:",
        "",
        markdown_table(_cells(cells)),
        "",
    ]
    return "\n".join(lines) + "\n"


def _p(p: float, floor: float) -> str:
    """A Monte Carlo p-value; at its floor, the bound it shows."""
    return f"<= {floor:.2g}" if p <= floor * (1 + 1e-9) else f"{p:.2g}"


def _cells(cells: pd.DataFrame) -> pd.DataFrame:
    wide = cells.assign(range=[f"{number(lo)}-{number(hi)}" for lo, hi in zip(cells.low, cells.high, strict=True)])
    out = wide.pivot_table(index=["n_points", "parameter", "published"], columns="hypothesis", values="range",
                           aggfunc="first", sort=False).reset_index()  # fmt: skip
    out.columns = ["N", "parameter", "published", *(f"`{c}`" for c in out.columns[3:])]
    out["published"] = out.published.map(number)
    out["parameter"] = out.parameter.map(lambda p: LABELS.get(p, p))
    return out


def verdicts(cells: pd.DataFrame, columns: pd.DataFrame, experiment: Experiment) -> list[str]:
    """Which hypotheses the published column is consistent with, by the whole-column p at 1 - CONFIDENCE."""
    alpha = 1 - CONFIDENCE
    study = experiment.settings.aggregation_study
    floor = 1 / (study.replications + 1)
    plausible = columns[columns.column_p >= alpha]
    best = columns.sort_values(["column_p", "column_distance"], ascending=[False, True]).iloc[0]
    if plausible.empty:
        head = (
            f"- **No reading of the aggregation makes the published {study.published_method} column likely** with "
            f"the stand-in: every whole-column p is below {alpha:g}. The closest is `{best.hypothesis}` "
            f"(p {_p(best.column_p, floor)}; its cells lie {best.column_distance:.1f} sd from the replications' "
            "means, in root mean square, where a replication's typically lie about 1)."
        )
    else:
        names = ", ".join(f"`{h}` (p {_p(p, floor)})" for h, p in zip(plausible.hypothesis, plausible.column_p,
                                                                         strict=True))  # fmt: skip
        head = (f"- **The published {study.published_method} column is consistent with** {names}; the others "
                f"give whole-column p below {alpha:g}.")  # fmt: skip
    own = cells[cells.hypothesis == best.hypothesis]
    outside = own[own.p_value < alpha]
    tail = (
        f"- Under `{best.hypothesis}`, {len(outside)} of {len(own)} published cells fall outside the central "
        f"{CONFIDENCE:.0%} range"
        + (": " + "; ".join(f"N = {r.n_points} {LABELS.get(r.parameter, r.parameter)} {number(r.published)} "
                            f"(range {number(r.low)}-{number(r.high)})" for r in outside.itertuples())
           if len(outside) else "")
        + "."
    )  # fmt: skip
    return [head, tail]


def figure(ctx, experiment: Experiment) -> None:
    return None


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    return []
