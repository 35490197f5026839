"""What every figure shares: a non-interactive backend, stable SVG output. Each kind draws its own (kinds/*/report).

matplotlib is set up when pyplot is first asked for (`from ...figures import plt` in a kind's report, or
`svg_text`), not when this module is imported: reading or diffing results never loads it.
"""

import functools
from io import StringIO
from types import ModuleType
from typing import Any


@functools.cache
def pyplot() -> ModuleType:
    """matplotlib.pyplot on the non-interactive Agg backend, with stable element ids in its SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.hashsalt"] = "rigidbench"
    return plt


def __getattr__(name: str) -> Any:
    if name == "plt":  # the kinds' reports draw with `plt`; it is made on first use
        return pyplot()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def svg_text(figure: Any) -> str:
    """The figure (a matplotlib Figure) as SVG text without the creation date, so that equal figures are equal
    files."""
    buffer = StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None})
    pyplot().close(figure)
    return buffer.getvalue()
