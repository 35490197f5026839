"""Figures, one small function per experiment name, each reading its result table."""

from collections.abc import Callable
from io import StringIO
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from .published import PAPER_SECONDS_PER_SAMPLE, PAPER_TIMING_MACHINE
from .results import write_atomically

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


FIGURES: dict[str, Callable[[pd.DataFrame], plt.Figure]] = {"fig4": fig4}


def save_svg(figure: plt.Figure, path: Path) -> None:
    """Write the figure as SVG without the creation date, atomically."""
    buffer = StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(figure)
    write_atomically(path, buffer.getvalue())
