"""The report section and figure of a noise-sweep experiment, from the result files."""

import pandas as pd

from ...config import Experiment
from ...figures import plt
from ...markdown import g
from ...markdown import table as markdown_table
from ...stats import SAME_TO_ROUNDING_DEG


def section(ctx, experiment: Experiment) -> str:
    """When does the estimator matter under noise: medians, agreement to rounding, equivalence."""
    settings = experiment.settings
    study = settings.noise_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    n_show = 100 if 100 in settings.sizes else settings.sizes[len(settings.sizes) // 2]
    cell = errors[(errors.scene == study.scenes[0]) & (errors.noise_kind == "isotropic") & (errors.n_points == n_show)]
    table = cell.pivot_table(index="noise", columns="estimator", values="median_rotation_deg")
    shown = pd.DataFrame({"noise / size": [g(v) for v in table.index]})
    for name in table.columns:
        shown[f"`{name}`"] = [g(v) for v in table[name]]

    levels = sorted(paired.noise.unique())
    equivalent_from = next((level for level in levels if paired[paired.noise >= level].equivalent.all()), None)
    zero_errors = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
    agreeing = paired[paired.same_to_rounding == paired.trials]
    differing = paired[paired.differs]
    lines = [
        f"## Noise sweep: when does the estimator matter? (`{experiment.name}`)",
        "",
        f"![Noise sweep]({ctx.link(experiment.figure)})",
        "",
        f"Gaussian noise with sigma from 0 to {max(study.levels):g} of the object's size (isotropic, and with "
        f"per-axis multipliers {', '.join(f'{v:g}' for v in study.anisotropy)} normalised to the same power), N = "
        f"{', '.join(f'{n:,}' for n in settings.sizes)}, on {' and '.join(study.scenes)} scenes; up to "
        f"{study.trials} random motions per cell, every estimator on the same draws. Each estimator is compared "
        f"with `{study.reference}` by the median paired difference of rotation errors and its distribution-free "
        f"{study.confidence:.0%} interval, counting draws where the two estimates are within "
        f"{SAME_TO_ROUNDING_DEG:g} deg of each other (the same answer to double precision) as ties; two "
        f"estimators are equivalent in a cell when they agree to rounding on every draw or the whole interval lies "
        f"within {study.equivalence_margin:g} of the reference's median error.",
        "",
        f"Median rotation error (degrees), {study.scenes[0]}, isotropic noise, N = {n_show}:",
        "",
        markdown_table(shown),
        "",
        f"- **The estimates are the same answer to rounding** in {len(agreeing)} of {len(paired)} comparisons "
        f"(every draw within {SAME_TO_ROUNDING_DEG:g} deg of `{study.reference}`'s estimate); the largest angle "
        f"between two estimates of one draw is {paired.max_estimate_difference_deg.max():.1g} deg.",
        f"- **Noise-free, what is left is each method's rounding:** median errors from "
        f"{zero_errors.iloc[0]:.1g} deg (`{zero_errors.index[0]}`) to {zero_errors.iloc[-1]:.1g} deg "
        f"(`{zero_errors.index[-1]}`), all far below any noise level of the sweep.",
        (
            f"- **From noise {equivalent_from:g} of the object's size up, they are indistinguishable:** every "
            f"estimator is equivalent to `{study.reference}` in every cell (scene, noise kind, N)."
            if equivalent_from is not None
            else "- No noise level makes every comparison equivalent under the stated margin."
        ),
        f"- {len(differing)} of {len(paired)} comparisons have an interval that excludes zero"
        + (": " + _exceptions(differing) if len(differing) else "."),
        "",
    ]
    return "\n".join(lines)


def _exceptions(differing: pd.DataFrame) -> str:
    cells = ", ".join(
        sorted({f"`{r.estimator}` at noise {r.noise:g}, N = {r.n_points}" for r in differing.itertuples()})
    )
    return cells + "."


def draw(table: pd.DataFrame) -> plt.Figure:
    """Median rotation error against isotropic noise, one panel per scene and size, one line per estimator."""
    table = table[(table.noise_kind == "isotropic") & (table.noise > 0)]
    scenes_, sizes = sorted(table.scene.unique()), sorted(table.n_points.unique())
    figure, axes = plt.subplots(
        len(scenes_),
        len(sizes),
        figsize=(3.0 * len(sizes), 3.0 * len(scenes_)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    for row, scene in enumerate(scenes_):
        for col, n in enumerate(sizes):
            ax = axes[row, col]
            cell = table[(table.scene == scene) & (table.n_points == n)]
            for i, (name, rows) in enumerate(cell.groupby("estimator", sort=True)):
                ax.plot(
                    rows.noise, rows.median_rotation_deg, marker="o", ms=2.5, lw=1, color=f"C{i}", label=name, alpha=0.8
                )
            ax.set(xscale="log", yscale="log", title=f"{scene}, N = {n:,}")
            ax.grid(True, alpha=0.3)
            if row == len(scenes_) - 1:
                ax.set_xlabel("noise sigma / object size")
            if col == 0:
                ax.set_ylabel("median rotation error (deg)")
    axes[0, 0].legend(fontsize=6)
    figure.suptitle("Noise sweep: every estimator on the same draws (isotropic noise)")
    figure.tight_layout()
    return figure


def figure(ctx, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["errors"].file))


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    errors = ctx.csv(experiment.outputs["errors"].file)
    paired = ctx.csv(experiment.outputs["paired"].file)
    zero = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
    rows = []
    if len(zero):
        best = [n for n, v in zero.items() if v <= 1.2 * zero.iloc[0]]
        rows.append(["noise-free data (calibration, synthetic tests)", ", ".join(f"`{n}`" for n in best),
                     f"median rounding error {zero.iloc[0]:.2g} deg against up to {zero.iloc[-1]:.2g}"])  # fmt: skip
    levels = sorted(paired.noise.unique())
    equivalent_from = next((level for level in levels if paired[paired.noise >= level].equivalent.all()), None)
    if equivalent_from is not None:
        rows.append(["noisy data", "any", f"all equivalent from noise {equivalent_from:g} of the object's size up"])
    return rows
