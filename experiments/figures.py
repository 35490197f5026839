"""Figures, one small function per experiment kind, each reading its result table."""

from collections.abc import Callable
from io import StringIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from .published import PAPER_SECONDS_PER_SAMPLE, PAPER_TIMING_MACHINE

plt.rcParams["svg.hashsalt"] = "rigidbench"  # stable element ids in the SVG


def fig4(table: pd.DataFrame) -> plt.Figure:
    """Log-log solution time against samples: single calls, batched per problem, the paper's 1 ms/sample."""
    figure, axes = plt.subplots(figsize=(7.5, 5))
    for i, (name, rows) in enumerate(table.groupby("estimator", sort=True)):
        color = f"C{i}"
        points_only = (rows["n_directions"] == 0).all() and (rows["n_samples"] > 3).any()
        label = name + (" (points only)" if points_only else "")
        axes.plot(rows["n_samples"], rows["median_s"], "o-", color=color, ms=3, label=f"{label}: one call")
        batched = rows.dropna(subset=["per_problem_batched_s"])
        axes.plot(
            batched["n_samples"],
            batched["per_problem_batched_s"],
            "s--",
            color=color,
            ms=2.5,
            lw=0.8,
            alpha=0.7,
            label=f"{label}: per problem, batched",
        )
    samples = sorted(table["n_samples"].unique())
    axes.plot(
        samples,
        [PAPER_SECONDS_PER_SAMPLE * n for n in samples],
        "k:",
        lw=1.5,
        label=f"paper: about {PAPER_SECONDS_PER_SAMPLE * 1e3:.1f} ms per sample on a {PAPER_TIMING_MACHINE}",
    )
    axes.set(
        xscale="log",
        yscale="log",
        xlabel="samples (3 points; then equal numbers of points and directions)",
        ylabel="solution time (s)",
        title="Fig. 4 regenerated: solution time against the number of samples",
    )
    axes.grid(True, which="major", alpha=0.3)
    axes.legend(fontsize=6.5, ncol=2, loc="upper left")
    figure.tight_layout()
    return figure


def noise(table: pd.DataFrame) -> plt.Figure:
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


def degenerate(table: pd.DataFrame) -> plt.Figure:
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
    figure.tight_layout()
    return figure


def mixed(table: pd.DataFrame) -> plt.Figure:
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


def icp_history(table: pd.DataFrame) -> plt.Figure:
    """Rotation error against iteration on the history pair: one panel per front-end, a line per estimator."""
    variants = list(dict.fromkeys(table.frontend))
    figure, axes = plt.subplots(1, len(variants), figsize=(3.4 * len(variants), 3.6), sharey=True, squeeze=False)
    for ax, variant in zip(axes[0], variants, strict=True):
        part = table[table.frontend == variant]
        for i, (name, rows) in enumerate(part.groupby("estimator", sort=True)):
            ax.plot(rows.iteration, rows.rotation_error_deg.clip(lower=1e-4), lw=1, color=f"C{i}", label=name)
        ax.set(yscale="log", xlabel="iteration", title=f"{table.pair.iloc[0]}: {variant}")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("rotation error against the ground truth (deg)")
    axes[0, -1].legend(fontsize=6)
    figure.tight_layout()
    return figure


# Figures by experiment kind (config.KINDS_WITH_FIGURES); each takes the experiment's tables by role.
FIGURES: dict[str, Callable[[dict[str, pd.DataFrame]], plt.Figure]] = {
    "timing": lambda tables: fig4(tables["timing"]),
    "noise-sweep": lambda tables: noise(tables["errors"]),
    "degenerate": lambda tables: degenerate(tables["outcomes"]),
    "mixed": lambda tables: mixed(tables["errors"]),
    "registration": lambda tables: icp_history(tables["history"]),
}


def svg_text(figure: plt.Figure) -> str:
    """The figure as SVG text without the creation date, so that equal figures are equal files."""
    buffer = StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(figure)
    return buffer.getvalue()
