"""What every figure shares: a non-interactive backend, titles and labels kept inside the canvas (`fit`), stable SVG
output. Each kind draws its own (kinds/*/report).

matplotlib is set up when pyplot is first asked for (`from ...figures import plt` in a kind's report, or
`svg_text`), not when this module is imported: reading or diffing results never loads it.
"""

import functools
import textwrap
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


MIN_WRAP_CHARACTERS = 12  # narrower than this a title is unreadable anyway: let it be cut rather than loop


def fit(figure: Any) -> Any:
    """The figure (a matplotlib Figure) with every title and axis label inside its canvas: constrained layout makes
    room for what the axes carry, and a title or label longer than its room (the figure's width for the suptitle,
    its axes' width or height otherwise) is wrapped, at a width measured in its own font. Returns the figure."""
    figure.set_layout_engine("constrained")
    for _ in range(2):  # wrapping moves the layout, which changes each axes' room: a second pass settles it
        figure.draw_without_rendering()
        renderer = figure.canvas.get_renderer()
        for text, room in _texts_and_room(figure):
            _wrap(text, room, renderer)
    figure.draw_without_rendering()
    return figure


def _texts_and_room(figure: Any) -> list[tuple[Any, float]]:
    """Each title and label with the length (pixels) it may take: the figure's texts (the suptitle) span the canvas
    less its padding; an axes' title and x label its width, its y label its height."""
    canvas = figure.bbox.width * 0.96
    found = [(text, canvas) for text in figure.texts]
    for ax in figure.axes:
        box = ax.get_position().transformed(figure.transFigure)
        found += [(ax.title, box.width), (ax.xaxis.label, box.width), (ax.yaxis.label, box.height)]
    return found


def _wrap(text: Any, room: float, renderer: Any) -> None:
    """Refill a text longer than `room` pixels (along its own direction) with the most characters a line can hold
    and still fit; a text that fits keeps its own line breaks."""

    def length() -> float:
        extent = text.get_window_extent(renderer)
        return extent.height if text.get_rotation() % 180 else extent.width

    words = " ".join(text.get_text().split())
    if not words or length() <= room:
        return
    width = len(words)
    while True:
        text.set_text(textwrap.fill(words, width))
        if (along := length()) <= room or width <= MIN_WRAP_CHARACTERS:
            return
        # Scale by the overshoot while it is large; close to the room, glyph widths vary: step a character.
        width = max(MIN_WRAP_CHARACTERS, int(width * room / along) if along > 1.05 * room else width - 1)


def svg_text(figure: Any) -> str:
    """The figure (a matplotlib Figure) as SVG text without the creation date, so that equal figures are equal
    files."""
    buffer = StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None})
    pyplot().close(figure)
    return buffer.getvalue()
