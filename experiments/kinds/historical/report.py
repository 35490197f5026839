"""The report section of a historical-svd experiment: which candidate defect, if any, gives the published SVD
column's pattern, with each condition computed from the result file."""

import pandas as pd

from ... import paper_values
from ...experiment import Experiment
from ...markdown import number
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...table3.protocol import PARAMETERS
from ...table3.wording import LABELS

SAME_RELATIVE = 1e-9
"""Two aggregates of the same draws equal to this relative are the same (exact solves agree to ~1e-13,
table3.toml), so a ratio interval within it of 1 counts as containing 1."""


def pattern(sd: pd.DataFrame, estimator: str, sizes: list[int]) -> dict[str, object]:
    """The published SVD column's three features, tested on one estimator's rows."""
    paper = paper_values.table3()
    svd, dq = (paper[paper.method == m].set_index("n_points") for m in ("SVD", "DQ"))
    rows = sd[sd.estimator == estimator].set_index("n_points").loc[sizes]
    equal_theta = bool(
        ((rows.ratio_theta_deg_low <= 1 + SAME_RELATIVE) & (rows.ratio_theta_deg_high >= 1 - SAME_RELATIVE)).all()
    )
    y_largest = int(((rows.sd_y > rows.sd_x) & (rows.sd_y > rows.sd_z)).sum())
    inside = 0
    for p in "xyz":
        target = svd.loc[sizes, f"sd_{p}"] / dq.loc[sizes, f"sd_{p}"]
        inside += int(((rows[f"ratio_{p}_low"] <= target) & (target <= rows[f"ratio_{p}_high"])).sum())
    cells = 3 * len(sizes)
    return {
        "equal_theta": equal_theta,
        "y_largest": y_largest,
        "ratios_inside": inside,
        "cells": cells,
        "reproduces": equal_theta and y_largest == len(sizes) and inside == cells,
    }


def section(ctx: ReportContext, experiment: Experiment) -> str:
    settings = experiment.settings
    sd = ctx.csv(experiment.outputs["sd"].file)
    reference = settings.historical.reference
    paper_sizes = set(paper_values.table3().n_points)
    sizes = [n for n in settings.sizes if n in paper_sizes]
    names = [n for n in dict.fromkeys(sd.estimator) if n != reference]
    patterns = {name: pattern(sd, name, sizes) for name in names}
    summary = pd.DataFrame(
        [
            [
                f"`{name}`",
                "yes" if p["equal_theta"] else "no",
                f"{p['y_largest']} of {len(sizes)}",
                f"{p['ratios_inside']} of {p['cells']}",
                _refused(sd, name),
                "**yes**" if p["reproduces"] else "no",
            ]
            for name, p in patterns.items()
        ],
        columns=[
            "estimator",
            "theta equal to DQ's",
            "y largest",
            "SVD/DQ ratio in the interval",
            "refused trials",
            "reproduces the SVD column",
        ],
    )
    lines = [
        f"## What the paper's SVD column could have been (`{experiment.name}`)",
        "",
        "Candidate defects of a 1991 SVD implementation, each registered as a documented historical variant "
        "(`estimators/historical/`, left out of every default estimator set), run on the Table 3 draws "
        f"(seed {experiment.seed}, the same as `table3`) beside `{reference}`. The published SVD column has three "
        f"features: the same theta as DQ, y the largest translation sd at every N, and SVD/DQ ratios of "
        f"{_published_ratios(sizes)} in translation. A variant reproduces a ratio when the published SVD/DQ ratio "
        f"lies in the 95% interval of its ratio to `{reference}` (paired "
        "bootstrap-t over the point sets, each with its draws).",
        "",
        markdown_table(summary),
        "",
        *verdicts(patterns),
        "",
        f"Per variant and N: the sd (ratio to `{reference}`, 95% interval):",
        "",
        markdown_table(_values(sd, names, sizes)),
        "",
    ]
    return "\n".join(lines) + "\n"


def _published_ratios(sizes: list[int]) -> str:
    paper = paper_values.table3()
    svd, dq = (paper[paper.method == m].set_index("n_points").loc[sizes] for m in ("SVD", "DQ"))
    ratio = (svd[["sd_x", "sd_y", "sd_z"]] / dq[["sd_x", "sd_y", "sd_z"]]).values
    return f"{ratio.min():.2f}-{ratio.max():.2f}"


def _refused(sd: pd.DataFrame, name: str) -> str:
    rows = sd[sd.estimator == name]
    failed, trials = int(rows.failed.sum()), int(rows.trials.sum())
    # A column without any failure reads back as floats (all NaN): only strings name a failure.
    kinds = "; ".join(sorted({f.split(":")[0] for f in rows.failures if isinstance(f, str) and f}))
    return f"{failed} of {trials}" + (f" ({kinds})" if kinds else "")


def _values(sd: pd.DataFrame, names: list[str], sizes: list[int]) -> pd.DataFrame:
    rows = []
    for name in names:
        for r in sd[(sd.estimator == name) & sd.n_points.isin(sizes)].itertuples():
            cells = [_cell(r._asdict(), p) for p in PARAMETERS]
            rows.append([f"`{name}`", r.n_points, *cells])
    return pd.DataFrame(rows, columns=["estimator", "N", *(LABELS[p] for p in PARAMETERS)])


def _cell(row: dict, p: str) -> str:
    return (
        f"{number(row[f'sd_{p}'])} ({row[f'ratio_{p}']:.2f}x, {row[f'ratio_{p}_low']:.2f}-{row[f'ratio_{p}_high']:.2f})"
    )


def verdicts(patterns: dict[str, dict]) -> list[str]:
    reproducing = [name for name, p in patterns.items() if p["reproduces"]]
    if reproducing:
        return [
            f"- **{', '.join(f'`{n}`' for n in reproducing)} reproduce(s) the published SVD column's pattern** "
            "(equal theta, y largest, every SVD/DQ ratio within its interval)."
        ]
    closest = max(patterns, key=lambda n: (patterns[n]["ratios_inside"], patterns[n]["y_largest"]))
    p = patterns[closest]
    with_y = [
        n
        for n, q in patterns.items()
        if q["equal_theta"] and q["y_largest"] == max(r["y_largest"] for r in patterns.values())
    ]
    correct = patterns.get("arun-svd")
    geometry = (
        [
            "- y is the largest translation sd at every N for the correct `arun-svd` as well, so on the stand-in that "
            "feature comes from the geometry and origin, not from a defect."
        ]
        if correct and correct["y_largest"] == max(q["y_largest"] for q in patterns.values())
        else []
    )
    return [
        f"- **No candidate defect reproduces the published SVD column.** The closest is `{closest}`: "
        f"{p['ratios_inside']} of {p['cells']} SVD/DQ ratios in the interval, y largest at {p['y_largest']} "
        f"N, theta {'equal to' if p['equal_theta'] else 'different from'} DQ's.",
        f"- Equal theta with y largest at the most N: {', '.join(f'`{n}`' for n in with_y) or 'none'}. "
        "Equal theta alone rules out every defect that changes the rotation (such as the uncentred "
        "cross-covariance) unless it leaves the angle unchanged.",
        *geometry,
    ]


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    return []
