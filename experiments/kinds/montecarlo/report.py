"""The report section of a monte-carlo experiment: the paper's Table 3 regenerated beside the first-order
prediction, the protocol's limits and the published values, with every verdict computed from the result files."""

import numpy as np
import pandas as pd
from matplotlib.ticker import NullFormatter

from ... import paper_values
from ...experiment import Experiment
from ...figures import fit, plt
from ...markdown import number
from ...markdown import table as markdown_table
from ...models import feeder
from ...report_context import ReportContext
from ...stats import SAME_TO_ROUNDING_DEG, holm
from ...table3.protocol import PARAMETERS
from ...table3.wording import LABELS, NOT_ATTAINABLE

UNLIKELY = 0.05
"""A published value the stated aggregation reaches with probability below this (and at least NOT_ATTAINABLE),
even with every point set at the limit of the protocol, is called unlikely."""
FIRST_ORDER_ALPHA = 0.05
"""The whole table departs from the first-order prediction when a cell's Holm-adjusted p falls below this."""
REGENERATED = "dq"  # the estimator whose column stands for all the exact ones (they agree to rounding)
STATED_READING = "the mean over the point sets of each set's sd, ddof 1"
READINGS_FILE = "table3_readings.csv"
"""The crossed readings study's cells; its stated-reading rows give each published cell's protocol range."""
STATED = {"aggregation": "mean_sd_ddof1", "origin": "corner", "sampling": "without"}
METHODS = {"DQ": REGENERATED, "SVD": "arun-svd"}  # the published column and the estimator regenerating it


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """The paper's Table 3 regenerated beside the published values, and what reproduces."""
    settings = experiment.settings
    sd = ctx.csv(experiment.outputs["sd"].file)
    agreement = ctx.csv(experiment.outputs["agreement"].file)
    limits = ctx.csv(experiment.outputs["limits"].file)
    seeds = ctx.csv(experiment.outputs["seeds"].file)
    readings = ctx.csv(READINGS_FILE) if (ctx.results_dir / READINGS_FILE).is_file() else None
    ranges, source = protocol_ranges(seeds, readings)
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
        f"{t.noise_draws} noise draws of each point set, averaged over the {t.point_sets} sets: the stated "
        "reading below. theta is the rotation angle of the estimated rotation, in degrees.",
        "",
        f"![Table 3 regenerated]({ctx.link(experiment.figure)})" if experiment.figure else "",
        "",
        "The paper's layout, published / regenerated (`arun-svd` for SVD, `dq` for DQ):",
        "",
        markdown_table(_paper_layout(sd, settings.sizes)),
        "",
        f"Per cell: the regenerated value; the protocol's expected value (over replications of the whole "
        f"protocol) with its 95% interval, a ratio estimate: the regenerated sets' mean sd over their mean "
        f"first-order sd, times the mean first-order sd of all the sets the protocol can draw, bootstrap-t over "
        f"the point sets, each resampled with its draws (tests/test_table3_coverage.py measures its coverage at "
        f"every N); the first-order prediction, the expected value of the "
        f"same aggregate for the same point sets from `estimators.covariance` (the Cramer-Rao bound, Sec. 15 of "
        f"the design notes), with the central 95% range of the aggregate given those sets and the two-sided p of "
        f"the regenerated value in it; the protocol's range, where 95% of replications of the whole protocol "
        f"fall under the stated reading ({source}); the limit, the lowest first-order sd that any N points in "
        f"the Feeder's box allow, for any origin and any order of the box's sides; the published values, each "
        f"with whether it reproduces (inside the protocol's range); for DQ, whether the stated aggregation can "
        f"fall to it at all: P is the probability that it does even with every point set at the limit, raw and "
        f"Holm-adjusted over the {len(limits)} distinct published values (not attainable below adjusted P = "
        f"{NOT_ATTAINABLE:g}, unlikely below {UNLIKELY:g}); for SVD, `arun-svd` / published.",
        "",
        markdown_table(_cells_table(sd, limits, ranges, shown, settings.sizes)),
        "",
        _agreement_sentence(sd, shown),
        "",
        f"Every estimator against `{shown}` (the rows of every estimator are in "
        f"[{experiment.outputs['sd'].file}]({ctx.link(experiment.outputs['sd'].file)})):",
        "",
        markdown_table(_estimators_table(sd, shown, settings.sizes)),
        "",
        f"Seed spread: each cell of `{seeds.estimator.iloc[0]}` over {seeds.seeds.iloc[0]} independent "
        f"replications of the whole protocol (streams apart from seed {experiment.seed}'s draws; with points "
        "only every exact estimator gives the same estimates to rounding, so one stands for all):",
        "",
        markdown_table(_seeds_table(seeds, experiment.seed)),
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
        *verdicts(sd, agreement, limits, ranges, experiment, source),
    ]
    return "\n".join(lines) + "\n"


def protocol_ranges(seeds: pd.DataFrame, readings: pd.DataFrame | None) -> tuple[pd.DataFrame, str]:
    """(n_points, parameter, method, low, high, reproduced per published cell; where the ranges come from): the
    readings study's stated-reading rows when it ran, else the seed spread, whose replications are exactly
    replications of the stated protocol (a coarser but exact range). The readings study counts only when it
    covers every size of this experiment."""
    paper = paper_values.table3()
    if readings is not None and set(seeds.n_points) <= set(readings["N"]):
        stated = readings[(readings[list(STATED)] == pd.Series(STATED)).all(axis=1)]
        frame = stated.rename(columns={"N": "n_points"})[
            ["n_points", "parameter", "method", "published", "low", "high", "reproduced"]
        ].copy()
        frame["reproduced"] = frame.reproduced.astype(str).str.lower() == "true"
        return frame.reset_index(drop=True), f"from the readings study, `{READINGS_FILE}`"
    rows = []
    for r in seeds.itertuples():
        for method in METHODS:
            cell = paper[(paper.method == method) & (paper.n_points == r.n_points)]
            if cell.empty:
                continue
            value = float(cell[f"sd_{r.parameter}"].iloc[0])
            rows.append([r.n_points, r.parameter, method, value, r.low, r.high, bool(r.low <= value <= r.high)])
    frame = pd.DataFrame(rows, columns=["n_points", "parameter", "method", "published", "low", "high", "reproduced"])
    return frame, f"2.5-97.5% quantiles of the {seeds.seeds.iloc[0]}-replication seed spread below"


def _range_of(ranges: pd.DataFrame, method: str, n: int, p: str):
    cell = ranges[(ranges.method == method) & (ranges.n_points == n) & (ranges.parameter == p)]
    return None if cell.empty else cell.iloc[0]


def _interval(value: float, low: float, high: float) -> str:
    return f"{number(value)} ({number(low)}-{number(high)})"


def feasibility(row) -> str:
    """The verdict on one published cell, from the Holm-adjusted probability of reaching it at the limit."""
    p = f"P = {row.probability_at_most:.2g}, Holm {row.probability_holm:.2g}"
    if row.probability_holm < NOT_ATTAINABLE:
        return f"**not attainable** ({p})"
    if row.probability_holm < UNLIKELY:
        return f"unlikely ({p})"
    return f"attainable ({p})"


def _limit_of(limits: pd.DataFrame, method: str, n: int, p: str):
    """The limits row of one published cell: its own, or the one both methods share."""
    cell = limits[
        (limits.n_points == n)
        & (limits.parameter == p)
        & limits.method.str.split(" and ").map(lambda methods: method in methods)
    ]
    return None if cell.empty else cell.iloc[0]


def _reproduces(cell) -> str:
    return "-" if cell is None else ("**yes**" if cell.reproduced else "no")


def _cells_table(
    sd: pd.DataFrame, limits: pd.DataFrame, ranges: pd.DataFrame, shown: str, sizes: list[int]
) -> pd.DataFrame:
    rows = []
    for n in sizes:
        ours = sd[(sd.estimator == shown) & (sd.n_points == n)].iloc[0]
        svd = sd[(sd.estimator == METHODS["SVD"]) & (sd.n_points == n)]
        for p in PARAMETERS:
            dq_range, svd_range = _range_of(ranges, "DQ", n, p), _range_of(ranges, "SVD", n, p)
            stated = dq_range if dq_range is not None else svd_range
            dq_limit = _limit_of(limits, "DQ", n, p)
            first_order = _interval(
                ours[f"predicted_sd_{p}"], ours[f"first_order_low_{p}"], ours[f"first_order_high_{p}"]
            )
            row = [
                n,
                LABELS[p],
                number(ours[f"sd_{p}"]),
                _interval(ours[f"expected_sd_{p}"], ours[f"sd_{p}_low"], ours[f"sd_{p}_high"]),
                f"{first_order}, p = {ours[f'first_order_p_{p}']:.2g}",
                "-" if stated is None else f"{number(stated.low)}-{number(stated.high)}",
                "-" if dq_limit is None else number(dq_limit.limit),
            ]
            row += (
                ["-", "-", "-"]
                if dq_range is None
                else [
                    number(dq_range.published),
                    _reproduces(dq_range),
                    feasibility(dq_limit) if dq_limit is not None else "-",
                ]
            )
            if svd_range is None or svd.empty:
                row += ["-", "-", "-"]
            else:
                ratio = svd.iloc[0][f"sd_{p}"] / svd_range.published
                row += [number(svd_range.published), f"{ratio:.2f}", _reproduces(svd_range)]
            rows.append(row)
    columns = [
        "N",
        "parameter",
        f"`{shown}`",
        "expected (95%)",
        "first order (95% given the sets), p",
        "protocol range",
        "limit",
        "published DQ",
        "DQ reproduces?",
        "DQ attainable?",
        "published SVD",
        "`arun-svd` / published",
        "SVD reproduces?",
    ]
    return pd.DataFrame(rows, columns=columns)


def _paper_layout(sd: pd.DataFrame, sizes: list[int]) -> pd.DataFrame:
    """Rows N; SVD x y z theta | DQ x y z theta, each cell published / regenerated."""
    paper = paper_values.table3()
    rows = []
    for n in sizes:
        row = [n]
        for method in ("SVD", "DQ"):
            pub = paper[(paper.method == method) & (paper.n_points == n)]
            ours = sd[(sd.estimator == METHODS[method]) & (sd.n_points == n)]
            for p in PARAMETERS:
                left = number(pub[f"sd_{p}"].iloc[0]) if len(pub) else "-"
                right = number(ours[f"sd_{p}"].iloc[0]) if len(ours) else "-"
                row.append(f"{left} / {right}")
        rows.append(row)
    return pd.DataFrame(rows, columns=["N", *(f"{m} {LABELS[p]}" for m in ("SVD", "DQ") for p in PARAMETERS)])


def _estimators_table(sd: pd.DataFrame, shown: str, sizes: list[int]) -> pd.DataFrame:
    """One line per N: the largest relative difference of any estimator's aggregate from `shown`'s, and whose."""
    rows = []
    for n in sizes:
        at_n = sd[sd.n_points == n].set_index("estimator")
        columns = [f"sd_{p}" for p in PARAMETERS]
        relative = (at_n[columns] / at_n.loc[shown, columns] - 1).abs().drop(index=shown)
        if relative.empty:
            continue
        name, column = relative.stack().idxmax()
        rows.append(
            [n, len(relative), f"{relative.loc[name, column]:.1g}", f"`{name}`", LABELS[column.removeprefix("sd_")]]
        )
    return pd.DataFrame(
        rows, columns=["N", "other estimators", "largest relative difference", "estimator", "parameter"]
    )


def _seeds_table(seeds: pd.DataFrame, seed: int) -> pd.DataFrame:
    rows = [
        [
            r.n_points,
            LABELS[r.parameter],
            number(r.value),
            f"{number(r.mean)} +- {number(r.sd)}",
            f"{number(r.low)}-{number(r.high)}",
            "yes" if r.low <= r.value <= r.high else "**no**",
        ]
        for r in seeds.itertuples()
    ]
    return pd.DataFrame(
        rows, columns=["N", "parameter", f"seed {seed}", "mean +- sd over seeds", "central 95%", f"seed {seed} inside?"]
    )


def _agreement_sentence(sd: pd.DataFrame, shown: str) -> str:
    """Each other estimator's largest relative difference from `shown` over every cell, and whether all of them
    are the same to rounding."""
    columns = [f"sd_{p}" for p in PARAMETERS]
    reference = sd[sd.estimator == shown].set_index("n_points")[columns]
    others = [name for name in sorted(set(sd.estimator)) if name != shown]
    if not others:
        return ""
    spread = {
        o: float((sd[sd.estimator == o].set_index("n_points")[columns] / reference - 1).abs().max().max())
        for o in others
    }
    same = max(spread.values()) < 1e-6
    return (
        f"The other estimators give standard deviations within a relative "
        f"{', '.join(f'{v:.1g} (`{o}`)' for o, v in spread.items())} of `{shown}`'s in every cell: "
        f"{'the same to rounding' if same else 'they differ beyond rounding'}."
    )


def verdicts(
    sd: pd.DataFrame,
    agreement: pd.DataFrame,
    limits: pd.DataFrame,
    ranges: pd.DataFrame,
    experiment: Experiment,
    source: str = "",
) -> list[str]:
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
    lines += _reproduced(ranges, source)
    lines += _infeasible(limits)
    lines += _rotation(sd, ranges, shown, experiment)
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
    paper = paper_values.table3()
    pub = {m: paper[paper.method == m].set_index("n_points") for m in ("SVD", "DQ")}
    sizes = [n for n in sizes if n in pub["DQ"].index]
    ours = {name: sd[sd.estimator == name].set_index("n_points").loc[sizes] for name in ("arun-svd", "dq")}
    columns = [f"sd_{p}" for p in "xyz"]
    published_ratio = (pub["SVD"].loc[sizes, columns] / pub["DQ"].loc[sizes, columns]).values
    ratio = (ours["arun-svd"][columns] / ours["dq"][columns]).values
    # The SVD/DQ ratio of one set of estimates: equal answers give 1 to rounding; an advantage of DQ needs > 1 by
    # more than the sampling spread of either column (their intervals).
    intervals_apart = (
        ours["arun-svd"][[f"{c}_low" for c in columns]].values > ours["dq"][[f"{c}_high" for c in columns]].values
    )
    low, high = published_ratio.min(), published_ratio.max()
    summary = f"the published SVD/DQ ratio of the translation sd is {low:.2f}-{high:.2f}"
    regenerated = (
        f"{ratio.min():.2f} in every cell"
        if f"{ratio.min():.2f}" == f"{ratio.max():.2f}"
        else f"{ratio.min():.2f}-{ratio.max():.2f}"
    )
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
    """Each cell's aggregate against its first-order distribution given the drawn point sets; the whole table
    departs when any cell's Holm-adjusted p (over the cells) falls below FIRST_ORDER_ALPHA."""
    rows = sd[sd.estimator == shown]
    p = np.concatenate([rows[f"first_order_p_{q}"].to_numpy() for q in PARAMETERS])
    cells = [f"N = {n} {LABELS[q]}" for q in PARAMETERS for n in rows.n_points]
    adjusted = holm(p)
    worst = int(np.argmin(adjusted))
    departure = max(float((rows[f"sd_{q}"] / rows[f"predicted_sd_{q}"] - 1).abs().max()) for q in PARAMETERS)
    holds = adjusted.min() >= FIRST_ORDER_ALPHA
    return [
        f"- **The first-order prediction {'holds' if holds else 'does not hold'}** given the drawn point sets: "
        f"each cell's regenerated aggregate is placed in its first-order distribution for those sets (each set's "
        f"sd is its predicted sd times a chi variable), two-sided p from {p.min():.2g} to {p.max():.2g}; the "
        f"smallest Holm-adjusted p over the {len(p)} cells is {adjusted[worst]:.2g} ({cells[worst]}), "
        f"{'not below' if holds else 'below'} {FIRST_ORDER_ALPHA:g} (the largest departure from the expected "
        f"value is {departure:.0%})"
        + (
            ", so the regenerated spread is what the noise model implies: the protocol is run as stated."
            if holds
            else "; the protocol's noise model or its implementation is in question."
        )
    ]


def _reproduced(ranges: pd.DataFrame, source: str) -> list[str]:
    """Per published column: the cells inside the protocol's range under the stated reading."""
    lines = []
    for method in ("DQ", "SVD"):
        cells = ranges[ranges.method == method]
        if cells.empty:
            continue
        inside = cells[cells.reproduced]
        listing = ", ".join(f"N = {r.n_points} {LABELS[r.parameter]}" for r in inside.itertuples())
        lines.append(
            f"- **Published {method} column: {len(inside)} of {len(cells)} cells reproduce** under the stated "
            f"reading ({STATED_READING}, corner origin, points without replacement): inside the protocol's "
            f"central 95% range ({source})" + (f": {listing}." if len(inside) else ".")
        )
    return lines


def _infeasible(limits: pd.DataFrame) -> list[str]:
    impossible = limits[limits.probability_holm < NOT_ATTAINABLE]
    unlikely = limits[(limits.probability_holm >= NOT_ATTAINABLE) & (limits.probability_holm < UNLIKELY)]
    reading = f"under the stated reading ({STATED_READING}), with the origin and the geometry free at the limit"

    def listing(frame: pd.DataFrame) -> str:
        return "; ".join(
            f"{r.method} N = {r.n_points} {LABELS[r.parameter]} {number(r.published)} (limit {number(r.limit)}, "
            f"P = {r.probability_at_most:.2g}, Holm {r.probability_holm:.2g})"
            for r in frame.itertuples()
        )

    if impossible.empty and unlikely.empty:
        return [
            f"- **Every published value is attainable** {reading}: no Holm-adjusted P over the {len(limits)} "
            f"distinct values is below {UNLIKELY:g}."
        ]
    lines = []
    if len(impossible):
        lines.append(
            f"- **{_count(len(impossible), 'published value')} no geometry or origin can produce** {reading} "
            f"(sigma 0.5 on every coordinate, points in the Feeder's box): {listing(impossible)}. "
            f"{'Each is' if len(impossible) > 1 else 'It is'} below the first-order limit "
            "(translation sigma / sqrt(N) at the best "
            "origin; theta at the largest inertia the box allows), and the stated aggregation reaches it with "
            f"that probability even with every point set at the limit (Holm-adjusted over the {len(limits)} "
            "distinct published values). An unbiased estimator cannot beat the limit; such a cell needs less "
            "noise, more draws or another aggregation (tested below)."
        )
    if len(unlikely):
        lines.append(f"- **Unlikely** {reading} (Holm-adjusted P < {UNLIKELY:g} at the limit): {listing(unlikely)}.")
    return lines


def _count(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _rotation(sd: pd.DataFrame, ranges: pd.DataFrame, shown: str, experiment: Experiment) -> list[str]:
    paper = paper_values.table3()
    pub = paper[paper.method == "DQ"].set_index("n_points")
    rows = sd[sd.estimator == shown].set_index("n_points")
    sizes = [n for n in experiment.settings.sizes if n in pub.index]
    theta = ranges[(ranges.method == "DQ") & (ranges.parameter == "theta_deg")].set_index("n_points")
    inside = [n for n in sizes if n in theta.index and theta.loc[n, "reproduced"]]
    verdict = (
        "inside the protocol's 95% range at every N"
        if len(inside) == len(sizes)
        else f"inside the protocol's 95% range at N = {', '.join(map(str, inside))} only"
        if inside
        else "outside the protocol's 95% range at every N"
    )
    lines = [
        f"- **Rotation:** the paper reports the same theta sd for both methods, as found here; under the stated "
        f"reading the published value is {verdict}."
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


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    """Standard deviation against N (log-log), one panel per parameter: the regenerated values with intervals,
    the first-order prediction and the limit as lines, the published SVD and DQ values as markers."""
    sd = ctx.csv(experiment.outputs["sd"].file)
    limits = ctx.csv(experiment.outputs["limits"].file)
    shown = REGENERATED if REGENERATED in set(sd.estimator) else sorted(sd.estimator)[0]
    rows = sd[sd.estimator == shown].sort_values("n_points")
    paper = paper_values.table3()
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6))
    for ax, p in zip(axes, PARAMETERS, strict=True):
        n = rows.n_points.values
        expected = rows[f"expected_sd_{p}"].values
        error = [expected - rows[f"sd_{p}_low"].values, rows[f"sd_{p}_high"].values - expected]
        ax.errorbar(n, expected, yerr=error, fmt="none", color="C0", capsize=3, label="expected (95% interval)")
        ax.plot(n, rows[f"sd_{p}"].values, "o", color="C0", label=shown)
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
    return fit(fig)


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    return []
