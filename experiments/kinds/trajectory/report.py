"""The report section and figure of a trajectory-alignment experiment, from the result files."""

import math

import numpy as np
import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...markdown import g
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from . import FITTED, NO_FIT

MAX_DIGITS = 16
"""Agreement is counted to at most 16 digits: a double carries no more, and equal values would count infinitely."""

CONFORMS_DIGITS = 9
"""The agreement the suite requires of its trajectory metrics (1e-9 relative to evo, issue 26): an aligner that
falls short of it on a pair is named."""


def digits(value: float, reference: float) -> float:
    """floor(-log10(|value - reference| / |reference|)), capped at MAX_DIGITS: the digits two numbers share."""
    if not (math.isfinite(value) and math.isfinite(reference)) or reference == 0:
        return float("nan")
    difference = abs(value - reference) / abs(reference)
    return float(MAX_DIGITS if difference == 0 else min(MAX_DIGITS, math.floor(-math.log10(difference))))


def _with_digits(ape: pd.DataFrame) -> pd.DataFrame:
    return ape.assign(digits=[digits(r, e) for r, e in zip(ape.rmse, ape.evo_rmse, strict=True)])


def _cases(ape: pd.DataFrame) -> list[tuple[str, str]]:
    """(pair, mode) in the table's order."""
    return list(dict.fromkeys(zip(ape.pair, ape["mode"], strict=True)))


def _statistics_table(ape: pd.DataFrame) -> str:
    rows = []
    for pair, mode in _cases(ape):
        part = ape[(ape.pair == pair) & (ape["mode"] == mode)]
        spread = float(np.ptp(part.rmse))
        rows.append(
            {
                "pair": pair,
                "mode": mode,
                "poses": int(part.poses.iloc[0]),
                "scale": g(part.scale.median()),
                "evo rmse (m)": f"{part.evo_rmse.iloc[0]:.10g}" if part.evo_rmse.notna().any() else "-",
                "rmse (m), median": f"{part.rmse.median():.10g}",
                "spread (m)": "-" if len(part) < 2 else f"{spread:.2g}",
                "relative spread": "-" if len(part) < 2 else f"{spread / part.rmse.median():.2g}",
                "aligner (ms), median": "-" if part.align_s.isna().all() else g(1e3 * part.align_s.median()),
            }
        )
    return markdown_table(pd.DataFrame(rows))


def _digits_table(ape: pd.DataFrame) -> str:
    """Digits of agreement with evo's rmse, a column per estimator (and one for the modes that fit nothing)."""
    wide = ape.pivot_table(index=["pair", "mode"], columns="estimator", values="digits", sort=False)
    order = [e for e in dict.fromkeys(ape.estimator) if e != NO_FIT] + ([NO_FIT] if NO_FIT in wide else [])
    wide = wide.reindex(index=pd.MultiIndex.from_tuples(_cases(ape)), columns=order)
    shown = wide.map(lambda d: "-" if pd.isna(d) else f"{int(d)}").reset_index()
    shown.columns = ["pair", "mode", *(f"`{e}`" if e != NO_FIT else "no fit" for e in order)]
    return markdown_table(shown)


def _findings(ape: pd.DataFrame) -> list[str]:
    if ape.evo_rmse.isna().all():
        return ["- evo did not import in the run that made these results, so no row is compared with evo's rmse."]
    fitted = ape[ape.estimator != NO_FIT]
    worst = fitted.groupby("estimator", sort=False).digits.min()
    short = worst[worst < CONFORMS_DIGITS]
    fine = worst[worst >= CONFORMS_DIGITS]
    findings = []
    if len(fine):
        fewest = int(fine.min())
        names = "Every estimator agrees" if not len(short) else ", ".join(f"`{e}`" for e in fine.index) + " agree"
        each = "" if fine.nunique() == 1 else " (fewest: " + ", ".join(f"`{e}` {int(d)}" for e, d in fine.items()) + ")"
        findings.append(
            f"- {names}, as the aligner, with evo's rmse to {fewest} or more digits on every pair and mode{each}."
        )
    for estimator, fewest in short.items():
        cases = fitted[(fitted.estimator == estimator) & (fitted.digits < CONFORMS_DIGITS)]
        where = ", ".join(f"{p} {m}" for p, m in zip(cases.pair, cases["mode"], strict=True))
        findings.append(f"- `{estimator}` agrees with evo to only {int(fewest)} digits ({where}).")
    unfitted = ape[ape.estimator == NO_FIT]
    if len(unfitted):
        findings.append(
            f"- Without a fit (none, origin) the APE agrees with evo's to {int(unfitted.digits.min())} or more digits."
        )
    if "faugeras-hebert" in set(fitted.estimator):
        findings.append(
            "- `faugeras-hebert`, the separate solve, takes its rotation from the centred points when no directions "
            "are given, as here, so it solves the same least-squares fit as the joint estimators."
        )
    if len(fitted):
        spread = fitted.groupby(["pair", "mode"]).rmse.agg(lambda r: np.ptp(r) / np.median(r)).max()
        findings.append(
            f"- The estimators' rmse differ by at most {spread:.2g} relative on any pair and mode: one fit, rounded "
            "differently by each; which estimator aligns does not change the metric."
        )
    if len(fitted):
        timed = _largest_fit_ms(fitted)
        findings.append(
            f"- The aligner's own time on the longest pair ({int(fitted.poses.max())} poses), median over its fits: "
            + ", ".join(f"`{e}` {g(ms)} ms" for e, ms in timed.items())
            + " (a loose column: it differs from run to run)."
        )
    metric = set(fitted[fitted["mode"] == "se3"].pair)  # a pair aligned rigidly is a metric estimate
    for pair, part in fitted[(fitted["mode"] == "sim3") & fitted.pair.isin(metric)].groupby("pair", sort=False):
        findings.append(
            f"- {pair}: the Sim(3) fit's scale is {part.scale.median():.6g}; the metric estimate's scale is right to "
            f"within {abs(part.scale.median() - 1):.1%}."
        )
    return findings


def _largest_fit_ms(fitted: pd.DataFrame) -> pd.Series:
    """Each estimator's median time (ms) over the fits of the pair with the most poses, fastest first."""
    largest = fitted[fitted.poses == fitted.poses.max()]
    return (1e3 * largest.groupby("estimator").align_s.median()).sort_values()


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """APE after alignment by every estimator, per pair and mode, and how closely each reproduces evo's."""
    ape = _with_digits(ctx.csv(experiment.outputs["ape"].file))
    lines = [f"## Trajectory alignment: evo's APE with every estimator as the aligner (`{experiment.name}`)", ""]
    if experiment.figure:
        lines += [f"![aligned trajectories]({ctx.link(experiment.figure)})", ""]
    lines += [
        f"{ape.pair.nunique()} real estimates (KITTI 00, TUM RGB-D) aligned to their ground truth in each of evo's "
        "modes that applies (none: as estimated; se3: the least-squares rigid fit; sim3: with Umeyama's scale on "
        "the estimator's rotation; scale: that scale alone; origin: the first poses made to coincide), each fit "
        "solved by every estimator. The APE of the translation part is in metres, with evo's statistics; evo's "
        "rmse is evo 1.38.1's own (`metrics.APE` after `align`/`align_origin`), computed in the same run; the "
        "aligner's time is the estimator's call alone. The modes none and origin fit nothing: one row each.",
        "",
        _statistics_table(ape),
        "",
        "Digits to which each aligner's rmse agrees with evo's, floor(-log10(|rmse - evo| / evo)), at most "
        f"{MAX_DIGITS}:",
        "",
        _digits_table(ape),
        "",
        *_findings(ape),
        "",
    ]
    return "\n".join(lines)


def _plane(reference: pd.DataFrame) -> tuple[str, str]:
    """The two axes along which the reference spreads most, in x, y, z order: the view from above the path (the
    third axis is the height, along which a vehicle or a hand-held camera moves least)."""
    spread = {axis: np.ptp(reference[axis]) for axis in "xyz"}
    dropped = min(spread, key=spread.get)
    first, second = (axis for axis in "xyz" if axis != dropped)
    return first, second


def draw(paths: pd.DataFrame) -> plt.Figure:
    """Each pair's aligned estimate over its ground truth, top view: one small panel a pair."""
    pairs = list(dict.fromkeys(paths.pair))
    columns = min(3, len(pairs))
    rows = math.ceil(len(pairs) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(2.9 * columns, 2.9 * rows + 0.4), squeeze=False)
    for ax, pair in zip(axes.flat, pairs, strict=False):
        part = paths[paths.pair == pair]
        reference, estimate = (part[part.trajectory == which] for which in ("reference", "estimate"))
        first, second = _plane(reference)
        ax.plot(reference[first], reference[second], lw=2.2, color="0.2", alpha=0.35, label="ground truth")
        ax.plot(estimate[first], estimate[second], lw=0.8, color="C1", label="aligned estimate")
        ax.set(aspect="equal", adjustable="datalim", xlabel=f"{first} (m)", ylabel=f"{second} (m)")
        ax.set_title(f"{pair}, {part['mode'].iloc[0]}", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(pairs) :]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8)
    return fit(figure)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["paths"].file))


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    ape = _with_digits(ctx.csv(experiment.outputs["ape"].file))
    fitted = ape[ape.estimator.isin(set(ape.estimator) - {NO_FIT}) & ape["mode"].isin(FITTED)]
    if fitted.empty or fitted.evo_rmse.isna().all():
        return []
    timed = _largest_fit_ms(fitted)
    return [
        [
            "aligning a trajectory to its ground truth (evo's APE)",
            "any estimator: the metric does not depend on the aligner",
            f"{ape.pair.nunique()} real pairs; every aligner agrees with evo's rmse to {int(fitted.digits.min())} or "
            f"more digits; a fit of {int(fitted.poses.max())} poses takes {g(timed.iloc[0])} ms "
            f"(`{timed.index[0]}`) to {g(timed.iloc[-1])} ms (`{timed.index[-1]}`)",
        ]
    ]
