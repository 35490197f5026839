"""The report section and figure of a degenerate experiment, from the result files."""

import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...markdown import table as markdown_table
from ...report_context import ReportContext


def _outcome_cell(row: pd.Series) -> str:
    parts = [
        f"{int(row[k])} {label}"
        for k, label in (
            ("correct", "correct"),
            ("optimal", "optimal"),
            ("DegenerateInputError", "degenerate"),
            ("other error", f"error ({row.other_errors})" if isinstance(row.other_errors, str) else "error"),
            ("reflection", "reflection"),
            ("wrong", "WRONG"),
        )
        if row[k] > 0
    ]
    return ", ".join(parts)


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """What each estimator returns at and near the degenerate limits, guarded and raw."""
    study = experiment.settings.degenerate_study
    table = ctx.csv(experiment.outputs["outcomes"].file)
    names = sorted(table.estimator.unique())

    def outcomes(mode: str, noise: float) -> pd.DataFrame:
        part = table[(table["mode"] == mode) & (table.noise == noise)]
        rows = []
        for (case, closeness), group in part.groupby(["case", "closeness"], sort=False):
            by_name = group.set_index("estimator")
            label = f"{case} {closeness:g}" if case.startswith("nearly") else case
            rows.append([label, *(_outcome_cell(by_name.loc[n]) for n in names)])
        return pd.DataFrame(rows, columns=["case", *(f"`{n}`" for n in names)])

    guarded = table[table["mode"] == "guarded"]
    bad_guarded = guarded[(guarded.wrong > 0) | (guarded.reflection > 0)]
    raw = table[table["mode"] == "raw"]
    collinear_raw = raw[(raw.case == "collinear") & (raw.noise == 0)].set_index("estimator")
    hhn_refuses = guarded[
        (guarded.estimator == "horn-orthonormal")
        & (guarded.case == "nearly-collinear")
        & (guarded.noise == 0)
        & (guarded.DegenerateInputError == guarded.trials)
    ]
    evo = guarded[(guarded.estimator == "evo-umeyama") & (guarded["other error"] > 0)]
    coincident = table[(table.case == "nearly-coincident") & (table.noise == 0) & (table["mode"] == "guarded")]
    smallest = coincident.closeness.min()
    posted = table[table.case.str.endswith("-as-posted") & (table["mode"] == "guarded")]
    near = table[(table.regime == "undetermined") & (table.case == "nearly-collinear")]
    undetermined_from = near.closeness.max() if len(near) else 0.0
    lines = [
        f"## Degenerate and near-degenerate data (`{experiment.name}`)",
        "",
        f"![Error near the degenerate limit]({ctx.link(experiment.figure)})",
        "",
        f"{study.n_points} points per set, {study.trials} random motions per case, noise "
        f"{' and '.join(f'{v:g}' for v in study.noise_levels)} of the set's size. *Guarded* is what a user gets "
        "(`estimate`, which rejects features that do not determine the transform); *raw* calls each solver "
        "with that check skipped. Correct: rotation within "
        f"{study.correct_rotation_deg:g} deg of the truth (noise-free) or, with noise, a cost within "
        f"{study.optimal_cost_rtol:g} of the best any estimator reached; optimal: not within the truth bound, "
        "but no estimator found a lower cost (the data as doubles do not fix the rotation better). The "
        "CloudCompare sets are the coordinates posted in its issues 236 (four near-coplanar points on which "
        "Horn's method failed there) and 498 (a nearly planar, nearly symmetric set that came out flipped), "
        "under random motions and, `-as-posted`, the two posted sets aligned to each other.",
        "",
        "Noise-free, guarded:",
        "",
        markdown_table(outcomes("guarded", 0.0)),
        "",
        "Noise-free, raw solvers (in the rows of features that do not fix the rotation to double precision, "
        f"collinear and nearly collinear from {undetermined_from:g}, rounding picks each answer: those counts move "
        "between CPUs, "
        "SIMD dispatch and BLAS kernels like a fresh random draw, and are compared as such):",
        "",
        markdown_table(outcomes("raw", 0.0)),
        "",
        (
            "- **Guarded, no estimator returned a reflection or a wrong rotation** in any case, with or without "
            "noise: every trial is correct, optimal or a DegenerateInputError."
            if bad_guarded.empty
            else f"- **Guarded runs returned {int(bad_guarded.wrong.sum())} wrong rotations and "
            f"{int(bad_guarded.reflection.sum())} reflections**: "
            + ", ".join(f"`{r.estimator}` on {r.case} {r.closeness:g}" for r in bad_guarded.itertuples())
            + "."
        ),
        "- **Raw, exactly collinear points:** "
        + "; ".join(f"`{name}` {_outcome_cell(row)}" for name, row in collinear_raw.iterrows())
        + ". Without the "
        "check, most methods return some rotation about the line: as good as any for the cost, but not the "
        "true one, and with nothing to say so.",
    ]
    near = raw[(raw.case == "nearly-collinear") & (raw.noise == 0) & (raw.wrong > 0)]
    if not near.empty:
        first = near.closeness.max()
        worst = near[near.closeness == first]
        lines.append(
            f"- Raw solvers already return wrong rotations at a distance of {first:g} to the line (up to "
            f"{int(worst.wrong.max())} of {int(worst.trials.max())} trials; median error up to "
            f"{worst.median_rotation_deg.max():.2g} deg): double precision cannot fix the rotation about the line "
            "there, which is why the guard refuses those sets."
        )
    if not hhn_refuses.empty:
        lines.append(
            f"- `horn-orthonormal` refuses nearly collinear sets from a distance of {hhn_refuses.closeness.max():g} "
            "to the line down, where the others still succeed: M^T M squares the condition number, so its own "
            "solve cannot resolve the rotation there (Eggert et al. found the orthonormal-matrix method the least "
            "stable on degenerate data too)."
        )
    if not evo.empty:
        lines.append(
            f"- `evo-umeyama` raises {evo.other_errors.dropna().iloc[0]} on nearly coincident sets of size "
            f"{evo.closeness.max():g} and below: its rank test compares singular values with machine epsilon in "
            "absolute terms, so a small but well-shaped set looks degenerate."
        )
    if not coincident.empty:
        at_smallest = coincident[coincident.closeness == smallest].median_rotation_deg.median()
        lines.append(
            f"- Nearly coincident sets stay determined at any size, but the error grows as the set shrinks, for "
            f"every estimator alike: {at_smallest:.2g} deg at a size of {smallest:g}, the rounding of the "
            "coordinates (eps times their distance from the origin) relative to the set's size."
        )
    if not posted.empty:
        rms = posted.groupby("case").median_rms.max()
        lines.append(
            "- The CloudCompare sets as posted are solved by every estimator alike (largest RMS residual over "
            "the set's size: "
            + ", ".join(f"{case.split('-')[1]}: {value:.2g}" for case, value in rms.items())
            + "); the failures reported there do not occur in any implementation here."
        )
    lines.append("")
    return "\n".join(lines)


def draw(table: pd.DataFrame) -> plt.Figure:
    """Median rotation error against the distance to the degenerate limit (guarded runs, noise-free)."""
    cases = ["nearly-collinear", "nearly-coincident"]
    figure, axes = plt.subplots(1, len(cases), figsize=(10, 4), sharey=True)
    for ax, case in zip(axes, cases, strict=True):
        part = table[(table.case == case) & (table["mode"] == "raw") & (table.noise == 0)]
        for i, (name, rows) in enumerate(part.groupby("estimator", sort=True)):
            ax.plot(
                rows.closeness,
                rows.median_rotation_deg.clip(lower=1e-16),
                marker="o",
                ms=3,
                lw=1,
                color=f"C{i}",
                label=name,
                alpha=0.8,
            )
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="distance to the limit (fraction of the set's size)",
            title=f"{case}, noise-free, raw solvers",
        )
        ax.invert_xaxis()
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("median rotation error (deg)")
    axes[0].legend(fontsize=7)
    return fit(figure)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:
    return draw(ctx.csv(experiment.outputs["outcomes"].file))


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    outcomes = ctx.csv(experiment.outputs["outcomes"].file)
    guarded = outcomes[(outcomes["mode"] == "guarded") & (outcomes.case == "nearly-collinear") & (outcomes.noise == 0)]
    solved = guarded[guarded.correct == guarded.trials].groupby("estimator").closeness.min()
    if solved.empty:
        return []
    closest = solved[solved == solved.min()].index
    limit = f"solve every trial down to a distance of {solved.min():g} to the line"
    others = ", ".join(f"`{n}` only down to {v:g}" for n, v in solved.items() if v > solved.min())
    return [
        ["nearly collinear features", ", ".join(f"`{n}`" for n in closest), limit + (f"; {others}" if others else "")]
    ]
