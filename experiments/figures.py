"""What every figure shares: a non-interactive backend, stable SVG output. Each kind draws its own (kinds/*/report)."""

from io import StringIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

plt.rcParams["svg.hashsalt"] = "rigidbench"  # stable element ids in the SVG

__all__ = ["plt", "svg_text"]


def svg_text(figure: plt.Figure) -> str:
    """The figure as SVG text without the creation date, so that equal figures are equal files."""
    buffer = StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None})
    plt.close(figure)
    return buffer.getvalue()
