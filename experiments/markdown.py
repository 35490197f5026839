"""Markdown pieces the report sections share: tables and number formats."""

import pandas as pd


def table(frame: pd.DataFrame) -> str:
    """A Markdown table of the frame's columns and rows."""
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "| " + " | ".join("---" for _ in frame.columns) + " |"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def g(value: float) -> str:
    """Three significant digits, or '-' for a missing value."""
    return "-" if pd.isna(value) else f"{value:.3g}"


def number(value: float, digits: int = 3) -> str:
    """Fixed `digits` decimals, or two significant digits for values smaller than that."""
    return f"{value:.{digits}f}" if abs(value) >= 10**-digits else f"{value:.2g}"
