"""The report section and figure of a noise-sweep experiment, from the result files.

Every verdict is computed from the tables with its condition here, so that a result that changes changes the
sentence: agreement to rounding, the noise-free rounding, equivalence, intervals that exclude zero, and how the
measured medians compare with the first-order prediction.
"""

import numpy as np
import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...first_order.verdicts import CHANCE, departing, inside_counts, within
from ...markdown import g
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...stats import SAME_TO_ROUNDING_DEG


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """When does the estimator matter under noise, and how well does first order predict the error."""
    settings = experiment.settings
    study = settings.noise_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    reference = paired.reference.iloc[0] if len(paired) else study.reference
    n_show = 100 if 100 in settings.sizes else settings.sizes[len(settings.sizes) // 2]
    kind_show = "isotropic" if "isotropic" in study.noise_kinds else study.noise_kinds[0]
    shown = (study.scenes[0], kind_show, n_show)
    lines = [
        f"## Noise sweep: when does the estimator matter? (`{experiment.name}`)",
        "",
        f"![Noise sweep]({ctx.link(experiment.figure)})",
        "",
        f"Gaussian noise with sigma from 0 to {max(study.levels):g} of the object's size (isotropic, and with "
        f"per-axis multipliers {', '.join(f'{v:g}' for v in study.anisotropy)} normalised to the same power), N = "
        f"{', '.join(f'{n:,}' for n in settings.sizes)}, on {' and '.join(study.scenes)} scenes; up to "
        f"{study.trials} random motions per cell, every estimator on the same draws. Each estimator is compared "
        f"with `{reference}` by the median paired difference of rotation errors and its distribution-free "
        f"{study.confidence:.0%} interval, counting draws where the two estimates are within "
        f"{SAME_TO_ROUNDING_DEG:g} deg of each other (the same answer to double precision) as ties; two "
        f"estimators are equivalent in a cell when they agree to rounding on every draw or the whole interval lies "
        f"within {study.equivalence_margin:g} of the reference's median error. The first-order prediction comes "
        f"from the covariance of each trial's own problem (`estimators.covariance`), {study.prediction_draws:,} "
        "Gaussian draws per cell pooled over its trials, for the trials each estimator returned.",
        "",
        f"`{reference}` on {shown[0]}, {shown[1]} noise, N = {shown[2]}: measured medians and 95th percentiles "
        f"(rotation in degrees, translation as a fraction of the object's size), the median's "
        f"{study.confidence:.0%} interval, and first order:",
        "",
        markdown_table(_shown_table(errors, paired, reference, shown)),
        "",
        f"- {_rounding_verdict(paired, reference)}",
        f"- {_noise_free_verdict(errors)}",
        f"- {_equivalence_verdict(paired, reference)}",
        f"- {_exclusion_verdict(paired)}",
        f"- {_first_order_verdict(errors, reference, study.confidence)}",
        "",
    ]
    return "\n".join(lines)


def _shown_table(errors: pd.DataFrame, paired: pd.DataFrame, reference: str, shown: tuple) -> pd.DataFrame:
    """One cell's levels: the reference's measured statistics beside first order, and how many estimators give
    the reference's answer to rounding on every draw."""
    in_cell = _in(errors, shown) & (errors.estimator == reference)
    rows = errors[in_cell].sort_values("noise")
    pairs = paired[_in(paired, shown)]
    same = (pairs.same_to_rounding == pairs.trials).groupby(pairs.noise).agg(["sum", "size"])
    both = {
        "median rotation": ("median_rotation_deg", "predicted_median_rotation_deg"),
        "p95 rotation": ("p95_rotation_deg", "predicted_p95_rotation_deg"),
        "median translation": ("median_translation", "predicted_median_translation"),
    }
    table = pd.DataFrame({"noise / size": [g(v) for v in rows.noise]})
    for label, (measured, predicted) in both.items():
        table[f"{label} (first order)"] = _two(rows[measured], rows[predicted], "{} ({})")
        if label == "median rotation":
            table["its interval"] = _two(rows.median_rotation_low_deg, rows.median_rotation_high_deg, "{}-{}")
    table[f"same as `{reference}` on every draw"] = [
        f"{same.loc[v, 'sum']} of {same.loc[v, 'size']}" if v in same.index else "-" for v in rows.noise
    ]
    return table


def _in(table: pd.DataFrame, cell: tuple) -> pd.Series:
    return (table.scene == cell[0]) & (table.noise_kind == cell[1]) & (table.n_points == cell[2])


def _two(first: pd.Series, second: pd.Series, form: str) -> list[str]:
    return [form.format(g(a), g(b)) for a, b in zip(first, second, strict=True)]


def _rounding_verdict(paired: pd.DataFrame, reference: str) -> str:
    agreeing = int((paired.same_to_rounding == paired.trials).sum())
    largest = paired.max_estimate_difference_deg.max()
    largest = f"the largest angle between two estimates of one draw is {largest:.1g} deg"
    if agreeing == len(paired):
        return (
            f"**Every estimate is `{reference}`'s to rounding:** in all {len(paired)} comparisons every draw is "
            f"within {SAME_TO_ROUNDING_DEG:g} deg of it; {largest}."
        )
    return (
        f"The estimates are `{reference}`'s to rounding ({SAME_TO_ROUNDING_DEG:g} deg) on every draw in {agreeing} "
        f"of {len(paired)} comparisons; {largest}."
    )


def _noise_free_verdict(errors: pd.DataFrame) -> str:
    """The noise-free medians against the smallest noise's: is what is left only each method's rounding?"""
    zero = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
    positive = errors[errors.noise > 0]
    if not len(zero) or not len(positive):
        return "The sweep has no noise-free level to set against a noisy one."
    smallest = positive[positive.noise == positive.noise.min()]
    floor = smallest.median_rotation_deg.min()
    spread = (
        f"median errors from {zero.iloc[0]:.1g} deg (`{zero.index[0]}`) to {zero.iloc[-1]:.1g} deg (`{zero.index[-1]}`)"
    )
    if zero.iloc[-1] < floor:
        return (
            f"**Noise-free, first order predicts 0 and what is left is each method's rounding:** {spread}, below "
            f"every median at the smallest noise, {smallest.noise.iloc[0]:g} ({floor:.1g} deg and up)."
        )
    return (
        f"Noise-free, {spread}: not below every median at the smallest noise, {smallest.noise.iloc[0]:g} "
        f"({floor:.1g} deg), so rounding matters there."
    )


def _equivalent_from(paired: pd.DataFrame) -> float | None:
    """The lowest noise level from which every comparison is equivalent, at it and every level above."""
    levels = sorted(paired.noise.unique())
    return next((level for level in levels if paired[paired.noise >= level].equivalent.all()), None)


def _equivalence_verdict(paired: pd.DataFrame, reference: str) -> str:
    level = _equivalent_from(paired)
    if level is None:
        return "No noise level makes every comparison equivalent under the stated margin."
    where = "At every noise level, from 0 up," if level == paired.noise.min() == 0 else f"From noise {level:g} up,"
    return (
        f"**{where} the estimators are indistinguishable:** every estimator is equivalent to `{reference}` in "
        "every cell (scene, noise kind, N)."
    )


def _exclusion_verdict(paired: pd.DataFrame) -> str:
    differing = paired[paired.differs]
    text = f"{len(differing)} of {len(paired)} comparisons have an interval that excludes zero"
    if not len(differing):
        return text + "."
    cells = sorted({f"`{r.estimator}` at noise {r.noise:g}, N = {r.n_points}" for r in differing.itertuples()})
    return f"{text}: {', '.join(cells)}."


def _first_order_verdict(errors: pd.DataFrame, reference: str, confidence: float) -> str:
    """How the reference's measured medians compare with first order, over the noisy cells, and whether any other
    estimator compares differently."""
    noisy = errors[errors.noise > 0]
    predicted = noisy[noisy.predicted_median_rotation_deg.notna()]
    mine = predicted[predicted.estimator == reference]
    if not len(mine):
        return f"First order predicts none of `{reference}`'s noisy cells."
    counts = inside_counts(mine)
    ratio = mine.median_rotation_deg / mine.predicted_median_rotation_deg
    text = (
        f"**First order against measured:** the first-order median lies inside `{reference}`'s measured median's "
        f"{confidence:.0%} interval in {counts['rotation']} of {len(mine)} noisy cells for rotation and "
        f"{counts['translation']} for translation (an exact prediction misses at most "
        f"{1 - confidence:.0%} of intervals by chance); measured over predicted median rotation "
        f"{ratio.min():.2f}-{ratio.max():.2f}."
    )
    departs = departing(mine, "noise", confidence)
    if departs is None:
        text += " Too few cells per noise level to tell a departure from chance."
    elif departs:
        text += (
            " It departs at noise "
            + ", ".join(
                f"{level:g} ({outside} of {cells} cells outside)" for level, (outside, cells) in departs.items()
            )
            + ", more than chance allows: first order no longer holds there."
        )
    else:
        text += (
            f" No noise level, up to {noisy.noise.max():g} of the object's size, has more cells outside than chance "
            f"allows (at {CHANCE:.0%} over all levels): first order holds over the whole sweep."
        )
    others = _others_against_first_order(predicted, reference, counts)
    unpredicted = sorted(set(noisy.estimator) - set(predicted.estimator))
    if unpredicted:
        text += f" No prediction for {', '.join(f'`{n}`' for n in unpredicted)} (not a minimiser of the cost)."
    return text + " " + others


def _others_against_first_order(predicted: pd.DataFrame, reference: str, counts: dict[str, int]) -> str:
    others = {}
    for name, rows in predicted[predicted.estimator != reference].groupby("estimator"):
        others[name] = inside_counts(rows)
    if not others:
        return ""
    different = {name: c for name, c in others.items() if c != counts}
    if not different:
        return "Every other estimator's medians give the same counts."
    return (
        "Other estimators differ: "
        + "; ".join(
            f"`{name}` {c['rotation']} (rotation) and {c['translation']} (translation)" for name, c in different.items()
        )
        + "."
    )


def draw(errors: pd.DataFrame, paired: pd.DataFrame, reference: str, margin: float) -> plt.Figure:
    """Per scene and noise kind: the reference's measured median rotation error with its interval and the
    first-order prediction against noise, one colour per N; their ratio; and every other estimator's paired
    difference from the reference, relative to its median error, with the interval's widest extent over N."""
    errors = errors[(errors.noise > 0) & (errors.estimator == reference)]
    paired = paired[paired.noise > 0]
    panels = list(dict.fromkeys(zip(errors.scene, errors.noise_kind, strict=True)))  # in the config's order
    figure, axes = plt.subplots(3, len(panels), figsize=(3.2 * len(panels), 8.4), sharex=True, squeeze=False)
    sizes = sorted(errors.n_points.unique())
    for col, (scene, kind) in enumerate(panels):
        cell = errors[(errors.scene == scene) & (errors.noise_kind == kind)]
        for i, n in enumerate(sizes):
            rows = cell[cell.n_points == n].sort_values("noise")
            _measured_and_predicted(axes[0, col], axes[1, col], rows, f"C{i}", f"N = {n:,}")
        pairs = paired[(paired.scene == scene) & (paired.noise_kind == kind)]
        _paired_panel(axes[2, col], pairs, cell, margin)
        axes[0, col].set(xscale="log", yscale="log", title=f"{scene}, {kind}")
        axes[2, col].set_xlabel("noise sigma / object size")
    axes[0, 0].set_ylabel("median rotation error (deg)")
    axes[1, 0].set_ylabel("measured / first-order median")
    axes[2, 0].set_ylabel(f"paired difference / {reference} median")
    axes[0, 0].legend(fontsize=6, title="markers: measured; lines: first order", title_fontsize=6, loc="upper left")
    for ax in axes[1, 1:]:
        ax.sharey(axes[1, 0])
    axes[2, -1].legend(fontsize=6, ncol=2, loc="upper right")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    figure.suptitle(f"Noise sweep: {reference} against first order, and every estimator against {reference}")
    return fit(figure)


def _measured_and_predicted(ax: plt.Axes, ratio_ax: plt.Axes, rows: pd.DataFrame, colour: str, label: str) -> None:
    median, low, high = rows.median_rotation_deg, rows.median_rotation_low_deg, rows.median_rotation_high_deg
    ax.errorbar(
        rows.noise,
        median,
        yerr=[median - low, high - median],
        fmt="o",
        ms=3,
        color=colour,
        label=label,
        capsize=2,
        lw=0.8,
    )
    ax.plot(rows.noise, rows.predicted_median_rotation_deg, color=colour, lw=1)
    predicted = rows.predicted_median_rotation_deg
    ratio_ax.errorbar(
        rows.noise,
        median / predicted,
        yerr=[(median - low) / predicted, (high - median) / predicted],
        fmt="o-",
        ms=3,
        color=colour,
        capsize=2,
        lw=0.8,
    )
    ratio_ax.axhline(1.0, color="k", lw=0.8)


def _paired_panel(ax: plt.Axes, pairs: pd.DataFrame, cell: pd.DataFrame, margin: float) -> None:
    """Each estimator's median paired difference over the reference's median error, the interval's widest extent
    over N as a bar, on a symmetric log axis with the equivalence margin shaded; exact ties sit at zero."""
    scale = cell.set_index(["n_points", "noise"]).median_rotation_deg
    relative = pairs.assign(scale=scale.reindex(pd.MultiIndex.from_frame(pairs[["n_points", "noise"]])).to_numpy())
    names = sorted(relative.estimator.unique())
    extent = 10 * margin  # the axis shows the margin and whatever lies beyond it
    for i, name in enumerate(names):
        rows = relative[relative.estimator == name]
        by_level = (
            pd.DataFrame(
                {
                    "low": rows.ci_low_deg / rows.scale,
                    "median": rows.median_rotation_difference_deg / rows.scale,
                    "high": rows.ci_high_deg / rows.scale,
                    "noise": rows.noise,
                }
            )
            .groupby("noise")
            .agg({"low": "min", "median": "median", "high": "max"})
        )
        x = by_level.index.to_numpy() * 10 ** (0.12 * (i - (len(names) - 1) / 2))  # side by side per level
        ax.errorbar(
            x,
            by_level["median"],
            yerr=[by_level["median"] - by_level.low, by_level.high - by_level["median"]],
            fmt="o",
            ms=2.5,
            color=f"C{i}",
            label=name,
            capsize=1.5,
            lw=0.8,
        )
        extent = max(extent, 2 * np.nanmax(np.abs(by_level[["low", "high"]].to_numpy()), initial=0.0))
    ax.axhspan(-margin, margin, color="0.85", zorder=0, label=f"equivalence margin +-{margin:g}")
    ax.set_yscale("symlog", linthresh=margin / 100)
    ax.set_ylim(-extent, extent)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    study = experiment.settings.noise_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    reference = paired.reference.iloc[0] if len(paired) else study.reference
    return draw(errors, paired, reference, study.equivalence_margin)


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    study = experiment.settings.noise_study
    errors = ctx.csv(experiment.outputs["errors"].file)
    paired = ctx.csv(experiment.outputs["paired"].file)
    zero = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
    rows = []
    if len(zero):
        best = [n for n, v in zero.items() if v <= 1.2 * zero.iloc[0]]
        rows.append(
            [
                "noise-free data (calibration, synthetic tests)",
                ", ".join(f"`{n}`" for n in best),
                f"median rounding error {zero.iloc[0]:.2g} deg against up to {zero.iloc[-1]:.2g}",
            ]
        )
    equivalent_from = _equivalent_from(paired)
    if equivalent_from is not None:
        rows.append(["noisy data", "any", f"all equivalent from noise {equivalent_from:g} of the object's size up"])
    reference = paired.reference.iloc[0] if len(paired) else study.reference
    noisy = errors[(errors.noise > 0) & (errors.estimator == reference) & errors.predicted_median_rotation_deg.notna()]
    if len(noisy) and departing(noisy, "noise", study.confidence) == {}:
        rows.append(
            [
                "predicting an estimate's error",
                "`estimators.covariance` (first order)",
                f"inside `{reference}`'s measured median's interval in {int(within(noisy, 'rotation').sum())} "
                f"of {len(noisy)} noisy cells of `{experiment.name}`, no noise level departing",
            ]
        )
    return rows
