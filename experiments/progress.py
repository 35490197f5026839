"""A minimal progress bar on stderr, shown only when stderr is a terminal."""

import sys
import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress(items: Iterable[T], total: int, label: str) -> Iterator[T]:
    """Yield `items`, drawing `label [#####     ] k/total` as they go when stderr is a terminal."""
    if not sys.stderr.isatty():
        yield from items
        return
    start = time.monotonic()
    for done, item in enumerate(items):
        _draw(label, done, total, time.monotonic() - start)
        yield item
    _draw(label, total, total, time.monotonic() - start)
    sys.stderr.write("\n")


def _draw(label: str, done: int, total: int, elapsed: float) -> None:
    width = 30
    filled = width * done // max(total, 1)
    sys.stderr.write(f"\r{label} [{'#' * filled}{' ' * (width - filled)}] {done}/{total} {elapsed:5.1f}s")
    sys.stderr.flush()
