"""Every figure the report draws keeps its titles and labels inside the canvas and shows plain text: drawn from the
committed results as the report draws them, and from the same tables cut to one panel or grown to many panels,
since a lab's configs have other scenes and front-ends than the committed ones."""

from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pandas as pd
import pytest
from matplotlib.text import Text

from rigidbench.experiments.figures import plt
from rigidbench.experiments.kinds import KINDS
from rigidbench.experiments.paths import RESULTS_DIR
from rigidbench.experiments.report import experiments_in
from rigidbench.experiments.report_context import ReportContext

PANEL_COLUMN = {
    "noise-sweep": "scene",
    "registration": "frontend",
    "trajectory": "pair",
}  # the kinds whose panel count the data set
MANY = 7  # panels in the grown figures


def one(frame: pd.DataFrame, column: str) -> pd.DataFrame:
    """The rows of the column's first value only."""
    return frame[frame[column] == frame[column].iloc[0]] if column in frame and len(frame) else frame


def many(frame: pd.DataFrame, column: str) -> pd.DataFrame:
    """The rows again under MANY - 1 further names of each value (the original names stay, as figures look some up)."""
    if column not in frame:
        return frame
    copies = [frame.assign(**{column: frame[column].astype(str) + f" copy {i}"}) for i in range(1, MANY)]
    return pd.concat([frame, *copies], ignore_index=True)


class ReshapedContext(ReportContext):
    """The committed results, each table passed through `reshape` as a figure reads it."""

    def __init__(self, reshape: Callable[[pd.DataFrame], pd.DataFrame]):
        super().__init__(RESULTS_DIR, RESULTS_DIR.parent / "paper")
        self.reshape = reshape

    def csv(self, name: str) -> pd.DataFrame:
        return self.reshape(super().csv(name))


def _variants() -> Iterator[tuple[str, str, Callable[[pd.DataFrame], pd.DataFrame]]]:
    drawn = [e for e in experiments_in(RESULTS_DIR) if e.figure]
    for experiment in drawn:
        yield experiment.name, "as committed", lambda frame: frame
        if column := PANEL_COLUMN.get(experiment.kind):
            yield experiment.name, "one panel", lambda frame, column=column: one(frame, column)
            yield experiment.name, "many panels", lambda frame, column=column: many(frame, column)


VARIANTS = list(_variants())


@contextmanager
def drawn_texts() -> Iterator[list[Text]]:
    """The text artists a draw of the canvas actually draws (tick labels outside the view exist but are not)."""
    drawn: list[Text] = []
    draw = Text.draw

    def recording(self, renderer):
        if self.get_visible() and self.get_text():
            drawn.append(self)
        return draw(self, renderer)

    Text.draw = recording
    try:
        yield drawn
    finally:
        Text.draw = draw


def test_every_figure_of_the_committed_results_is_checked():
    kinds = {e.kind for e in experiments_in(RESULTS_DIR) if e.figure}
    assert kinds == {name for name, kind in KINDS.items() if kind.draws_figure}
    assert set(PANEL_COLUMN) <= kinds


@pytest.mark.parametrize(("name", "variant", "reshape"), VARIANTS, ids=[f"{n}-{v}" for n, v, _ in VARIANTS])
def test_titles_and_labels_stay_inside_the_canvas_as_plain_text(name, variant, reshape):
    experiment = next(e for e in experiments_in(RESULTS_DIR) if e.name == name)
    figure = KINDS[experiment.kind].report_module().figure(ReshapedContext(reshape), experiment)
    try:
        with drawn_texts() as texts:
            figure.canvas.draw()
        renderer = figure.canvas.get_renderer()
        canvas = figure.bbox
        assert texts, "the figure draws no text"
        outside = [
            (t.get_text(), tuple(round(v) for v in t.get_window_extent(renderer).extents))
            for t in texts
            if not canvas.contains(*t.get_window_extent(renderer).min)
            or not canvas.contains(*t.get_window_extent(renderer).max)
        ]
        assert not outside, f"{name} ({variant}): texts outside the canvas {canvas.extents}: {outside}"
        backticks = [t.get_text() for t in texts if "`" in t.get_text()]
        assert not backticks, f"{name} ({variant}): Markdown backticks in {backticks}"
    finally:
        plt.close(figure)
