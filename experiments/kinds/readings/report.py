"""The report section of a readings experiment: under which readings of the unstated protocol each published Table 3
value reproduces, which reading fits the published columns best, and what no reading can reach, all computed from
the result files."""

import pandas as pd

from ...experiment import Experiment
from ...markdown import number
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...table3.wording import LABELS, NOT_ATTAINABLE
from . import AGGREGATIONS, METHODS, ORIGINS, SAMPLINGS, STATED

ALPHA = 0.05
DESCRIPTIONS = {
    "mean_sd_ddof1": "the mean over the sets of each set's sd (ddof 1; the suite's Table 3)",
    "mean_sd_ddof0": "the same with ddof 0",
    "median_sd": "the median of the sets' sds",
    "single_set": "one point set's sd over its draws",
    "pooled": "the sd of all sets x draws together",
    "rms_sd": "the root mean square of the sets' sds",
}
STABLE_SE = 0.005
"""A range end whose standard error is at most this share of it keeps its two significant digits (mostly)."""
AGREEMENT_KS_SHARE = 0.03
"""The first-order model stands in for full Monte Carlo when at most this share of the cells' Kolmogorov-Smirnov
tests (exact against first-order replications) reject at 1% (1% expected by chance), and the exact replications fall
inside the first-order 95% ranges 95% of the time within three binomial standard errors."""


def reading_label(aggregation: str, origin: str, sampling: str) -> str:
    return f"`{aggregation}` / `{origin}` / `{sampling}`"


def section(ctx: ReportContext, experiment: Experiment) -> str:
    study, trials = experiment.settings.readings, experiment.settings.trials
    cells = ctx.csv(experiment.outputs["cells"].file)
    columns = ctx.csv(experiment.outputs["columns"].file)
    limits = ctx.csv(experiment.outputs["limits"].file)
    check = ctx.csv(experiment.outputs["check"].file)
    readings = len(AGGREGATIONS) * len(ORIGINS) * len(SAMPLINGS)
    lines = [
        f"### Table 3 under every unstated reading of its protocol (`{experiment.name}`)",
        "",
        "The paper states the protocol's sizes, sets, draws and noise, but not three choices that move every "
        f"number: how the {trials.point_sets} sets' sds become one (aggregation: "
        + "; ".join(f"`{a}`, {DESCRIPTIONS[a]}" for a in AGGREGATIONS)
        + "), where the model's origin is (which moves every translation sd: `corner`, the stand-in's lowest box "
        "corner as in the suite's Table 3; `centroid` of the 32 vertices; `box_centre`; and the box's other seven "
        "corners, `corner_xz` at the largest x and z), and whether a set's points are drawn `without` or `with` "
        f"replacement. Crossed, they make {readings} readings. Under each, every cell's distribution over "
        f"replications of the whole protocol comes from {study.replications:,} first-order replications per "
        "sampling and N (each set's estimates Gaussian with the covariance of `estimators.covariance`, their "
        "scatter drawn from its Wishart law); a published value is reproduced when it lies inside the central 95% "
        "range. The whole-column p compares the published column's distance from the replications (root mean "
        "square over its 16 cells of the distance from the cell's mean, in sds of the log-aggregate) with every "
        "replication's.",
        "",
        _check_sentence(check, study.exact_replications, study.estimator),
        "",
        _stability_sentence(cells, study.replications),
        "",
        f"Whole-column p of the published columns under each reading (origins: `corner` / `centroid` / "
        f"`box_centre`, then the best of all {len(ORIGINS)}):",
        "",
        markdown_table(_columns_table(columns, 1 / (study.replications + 1))),
        "",
        "#### Which readings reproduce Table 3",
        "",
        *verdicts(cells, columns, limits, 1 / (study.replications + 1)),
        "",
        f"Per distinct published value: the readings (of {len(ORIGINS) * len(SAMPLINGS)} origins x samplings per "
        "aggregation) under which it lies inside the 95% range, and whether the stated reading "
        f"({reading_label(*STATED)}) does:",
        "",
        markdown_table(_cells_table(cells)),
        "",
        "At the protocol's limit (every point set at the lowest sd any geometry, origin and sampling allow), the "
        "probability that each aggregation falls to the published value, raw and Holm-adjusted over the "
        f"{limits.groupby('aggregation').size().iloc[0]} distinct published values (SVD and DQ share their theta "
        f"values); below {NOT_ATTAINABLE:g} a value is not attainable under that aggregation:",
        "",
        markdown_table(_limits_table(limits)),
        "",
    ]
    return "\n".join(lines) + "\n"


def _p(p: float, floor: float = 0.0) -> str:
    """A p-value; a Monte Carlo one at its floor (1 / (replications + 1)) shows the bound."""
    return f"<= {floor:.1g}" if p <= floor * (1 + 1e-9) else f"{p:.2g}"


def _columns_table(columns: pd.DataFrame, floor: float) -> pd.DataFrame:
    rows = []
    for aggregation in AGGREGATIONS:
        for sampling in SAMPLINGS:
            row = [f"`{aggregation}`", f"`{sampling}`"]
            for method in METHODS:
                part = columns[
                    (columns.aggregation == aggregation) & (columns.sampling == sampling) & (columns.method == method)
                ].set_index("origin")
                best = part.column_p.idxmax()
                row += [
                    " / ".join(_p(part.loc[o, "column_p"], floor) for o in ORIGINS[:3]),
                    f"{_p(part.loc[best, 'column_p'], floor)} (`{best}`)",
                ]
            rows.append(row)
    header = ["aggregation", "sampling"]
    for method in METHODS:
        header += [f"{method}: three origins", f"{method}: best origin"]
    return pd.DataFrame(rows, columns=header)


def _check_sentence(check: pd.DataFrame, exact_replications: int, estimator: str) -> str:
    """Whether the first-order model stands in for full Monte Carlo, by `AGREEMENT_KS_SHARE` and the coverage."""
    rejected = float((check.ks_p < 0.01).mean())
    coverage = float(check.exact_in_range.mean())
    binomial = 3 * (0.95 * 0.05 / (exact_replications * len(check))) ** 0.5
    agrees = rejected <= AGREEMENT_KS_SHARE and abs(coverage - 0.95) <= max(binomial, 0.005)
    worst = check.loc[(check.median_ratio - 1).abs().idxmax()]
    return (
        f"**The first-order model {'stands in for' if agrees else 'does not stand in for'} full Monte Carlo.** "
        f"Checked against {exact_replications} replications per sampling and N with real `{estimator}` estimates "
        f"(origins moved exactly, t' = t + R o) in all {len(check)} cells: the exact replications fall inside the "
        f"first-order 95% ranges {coverage:.1%} of the time; a Kolmogorov-Smirnov test of the two rejects at 1% in "
        f"{rejected:.1%} of the cells (1% expected by chance); the medians differ by at most "
        f"{abs(worst.median_ratio - 1):.1%} ({reading_label(worst.aggregation, worst.origin, worst.sampling)}, "
        f"N = {worst.N} {LABELS[worst.parameter]})." + ("" if agrees else " The ranges below are first order only.")
    )


def _stability_sentence(cells: pd.DataFrame, replications: int) -> str:
    """How far the range ends can move with another seed: their Monte Carlo standard errors."""
    worst = cells.loc[cells.range_relative_se.idxmax()]
    stable = float((cells.range_relative_se <= STABLE_SE).mean())
    return (
        f"With {replications:,} replications the Monte Carlo standard error of a range end is at most "
        f"{STABLE_SE:.1%} of it (two significant digits hold) in {stable:.0%} of the cells; the largest, "
        f"{worst.range_relative_se:.1%}, is in {reading_label(worst.aggregation, worst.origin, worst.sampling)} "
        f"N = {worst.N} {LABELS[worst.parameter]}, where few replications reach the range's ends."
    )


def _grouped(readings: pd.DataFrame) -> str:
    """Readings listed compactly: an aggregation with every reading once, else per sampling its origins."""
    if readings.empty:
        return "none"
    parts = []
    for aggregation in AGGREGATIONS:
        own = readings[readings.aggregation == aggregation]
        if len(own) == len(ORIGINS) * len(SAMPLINGS):
            parts.append(f"`{aggregation}` (every origin and sampling)")
            continue
        for sampling in SAMPLINGS:
            origins = own[own.sampling == sampling].origin
            if len(origins):
                where = "every origin" if len(origins) == len(ORIGINS) else ", ".join(f"`{o}`" for o in origins)
                parts.append(f"`{aggregation}` `{sampling}` ({where})")
    return "; ".join(parts)


def cell_readings(cells: pd.DataFrame, method: str, n: int, parameter: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(the readings under which one published cell is in range, those under which it is not)."""
    own = cells[(cells.method == method) & (cells["N"] == n) & (cells.parameter == parameter)]
    return own[own.reproduced], own[~own.reproduced]


def cell_sentence(cells: pd.DataFrame, method: str, n: int, parameter: str) -> str:
    """Under which readings one published cell is in range, and under which not."""
    inside, outside = cell_readings(cells, method, n, parameter)
    value = (inside if len(inside) else outside).published.iloc[0]
    stated = "the stated reading among them" if _is_stated(inside).any() else "the stated reading not among them"
    return (
        f"{method} N = {n} {LABELS[parameter]} = {number(value)} is in range under {len(inside)} of "
        f"{len(inside) + len(outside)} readings ({stated}): {_grouped(inside)}; it is not under {_grouped(outside)}."
    )


def _is_stated(frame: pd.DataFrame) -> pd.Series:
    return (frame.aggregation == STATED[0]) & (frame.origin == STATED[1]) & (frame.sampling == STATED[2])


def most_likely(columns: pd.DataFrame, method: str) -> pd.Series:
    """The reading under which the published column is most likely: the highest whole-column p, then the smallest
    distance."""
    own = columns[columns.method == method]
    return own.sort_values(["column_p", "column_distance"], ascending=[False, True], kind="stable").iloc[0]


def verdicts(cells: pd.DataFrame, columns: pd.DataFrame, limits: pd.DataFrame, floor: float) -> list[str]:
    """The section's conclusions, each computed from the result files by the rule its sentence states."""
    lines = []
    for method in METHODS:
        best = most_likely(columns, method)
        stated = columns[_is_stated(columns) & (columns.method == method)].iloc[0]
        plausible = columns[(columns.method == method) & (columns.column_p >= ALPHA)]
        lines.append(
            f"- **The published {method} column is most likely under "
            f"{reading_label(best.aggregation, best.origin, best.sampling)}** "
            f"(whole-column p {_p(best.column_p, floor)}, "
            f"{best.reproduced_cells} of {best.cells} cells in range); under the stated reading p is "
            f"{_p(stated.column_p, floor)} ({stated.reproduced_cells} of {stated.cells} in range). "
            + (
                f"{len(plausible)} of {len(columns[columns.method == method])} readings "
                f"{'gives' if len(plausible) == 1 else 'give'} p >= {ALPHA:g}."
                if len(plausible)
                else f"No reading gives p >= {ALPHA:g}: the column as a whole fits none of them."
            )
        )
        lines.append(
            f"- **Noise, {method}:** under the stated reading the {method} column fits best at sigma = "
            f"{stated.sigma_best:.3g} (whole-column p {_p(stated.sigma_best_p, floor)} there); "
            + (
                f"the sigmas at which its p is at least {ALPHA:g} are {stated.sigma_low:.3g}-{stated.sigma_high:.3g}."
                if pd.notna(stated.sigma_low)
                else f"at no sigma is its p at least {ALPHA:g}: the column's shape, not its level, is what misses."
            )
        )
    lines += _theta_fall(columns)
    lines += _not_attainable(cells, limits)
    return lines


def _theta_fall(columns: pd.DataFrame) -> list[str]:
    own = columns[columns.method == "DQ"].dropna(subset=["theta_ratio_published"])
    if own.empty:
        return []
    inside = own[own.theta_ratio_reproduced.astype(bool)]
    published_ratio = own.theta_ratio_published.iloc[0]
    low, high = own.theta_ratio_low.min(), own.theta_ratio_high.max()
    return [
        f"- **theta's fall from N = 10 to 30** (published {published_ratio:.2f}x, the same for both methods) lies "
        f"inside the 95% range under {len(inside)} of {len(own)} readings"
        + (f": {_grouped(inside)}" if len(inside) else "")
        + f"; across all readings the ranges span {low:.2f}-{high:.2f}x."
    ]


def _not_attainable(cells: pd.DataFrame, limits: pd.DataFrame) -> list[str]:
    """For each value some aggregation cannot reach even at the limit: the aggregations that cannot, and the
    readings under which it is in range nonetheless."""
    lines = []
    impossible = limits[limits.probability_holm < NOT_ATTAINABLE]
    for (methods, n, parameter), group in impossible.groupby(["methods", "N", "parameter"], sort=False):
        method = methods.split(" and ")[0]
        value = group.published.iloc[0]
        lines.append(
            f"- **Not attainable under {', '.join(f'`{a}`' for a in group.aggregation)}** (Holm-adjusted P < "
            f"{NOT_ATTAINABLE:g} at the limit, any origin or sampling): {methods} N = {n} {LABELS[parameter]} = "
            f"{number(value)}. " + cell_sentence(cells, method, n, parameter)
        )
    return lines


def _cells_table(cells: pd.DataFrame) -> pd.DataFrame:
    rows = []
    seen = set()
    for (_, n, parameter), own in cells.groupby(["method", "N", "parameter"], sort=False):
        value = own.published.iloc[0]
        if (n, parameter, value) in seen:
            continue  # a theta value both methods share: stated once
        seen.add((n, parameter, value))
        shared = cells[(cells["N"] == n) & (cells.parameter == parameter) & (cells.published == value)].method.unique()
        row = [" and ".join(shared), n, LABELS[parameter], number(value)]
        row += [f"{int(own[own.aggregation == a].reproduced.sum())}" for a in AGGREGATIONS]
        stated = own[_is_stated(own)].iloc[0]
        row.append(f"{'yes' if stated.reproduced else 'no'} ({number(stated.low)}-{number(stated.high)})")
        rows.append(row)
    return pd.DataFrame(
        rows,
        columns=[
            "method",
            "N",
            "parameter",
            "published",
            *(f"`{a}`" for a in AGGREGATIONS),
            "stated reading (95% range)",
        ],
    )


def _limits_table(limits: pd.DataFrame) -> pd.DataFrame:
    out = limits.assign(
        cell=[f"{p:.2g} ({h:.2g})" for p, h in zip(limits.probability_at_most, limits.probability_holm, strict=True)]
    )
    wide = out.pivot_table(
        index=["methods", "N", "parameter", "published", "limit"],
        columns="aggregation",
        values="cell",
        aggfunc="first",
        sort=False,
    ).reset_index()
    wide = wide[["methods", "N", "parameter", "published", "limit", *AGGREGATIONS]]
    wide["parameter"] = wide.parameter.map(LABELS)
    wide["published"] = wide.published.map(number)
    wide["limit"] = wide["limit"].map(number)
    wide.columns = ["method", "N", "parameter", "published", "limit", *(f"`{a}` P (Holm)" for a in AGGREGATIONS)]
    return wide


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    return []
