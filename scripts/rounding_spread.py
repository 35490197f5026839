"""How far rounding moves each committed result column between platforms: the measurement behind the tolerances.

    scripts/rounding-spread.sh DIR          # regenerate everything under each platform variant into DIR/<variant>
    .venv/bin/python scripts/rounding_spread.py results DIR/*   # the spread of every column against results/

For each table, column and row regime (where the table has one), prints the largest absolute and relative
difference and the largest ratio in decades between the first folder and any other, with the tolerance the config
declares and whether it holds: set a tolerance from the measured spread with a margin, and write both beside it.
Rows are matched as `rigidbench diff` matches them (`diff.rows_by_identity`).
"""

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from rigidbench.experiments.config import Output, all_configs
from rigidbench.experiments.diff import rows_by_identity


def _pairs(expected: pd.DataFrame, actual: pd.DataFrame, output: Output, column: str) -> np.ndarray:
    """The (expected, actual) values of `column` in the rows both tables hold, as diff matches rows: shape (n, 2)."""
    keys = list(output.identifiers)
    found = rows_by_identity(actual, keys)
    pairs = [
        (row[column], found[key][1][column])
        for key, (_, row) in rows_by_identity(expected, keys).items()
        if key in found
    ]
    return np.array(pairs, dtype=float).reshape(-1, 2)


def _spread(pairs: np.ndarray) -> tuple[float, float, float]:
    e, a = pd.Series(pairs[:, 0]), pd.Series(pairs[:, 1])
    both = e.notna() & a.notna()
    e, a = e[both], a[both]
    absolute = float((a - e).abs().max()) if len(e) else 0.0
    nonzero = e != 0
    relative = float(((a - e).abs()[nonzero] / e[nonzero].abs()).max()) if nonzero.any() else 0.0
    positive = (e > 0) & (a > 0)
    decades = float((a[positive] / e[positive]).map(math.log10).abs().max()) if positive.any() else 0.0
    return absolute, relative, decades


def main(folders: list[Path]) -> None:
    reference, others = folders[0], folders[1:]
    print("| table | column | regime | max abs | max rel | max decades | tolerance | holds |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for experiment in all_configs():
        for output in experiment.outputs.values():
            if not (reference / output.file).is_file():
                continue
            expected = pd.read_csv(reference / output.file)
            tables = [pd.read_csv(f / output.file) for f in others if (f / output.file).is_file()]
            regimes = sorted(expected[output.regime_column].unique()) if output.regime_column else [None]
            for column in expected.columns:
                if column in output.identifiers or not pd.api.types.is_numeric_dtype(expected[column]):
                    continue
                for regime in regimes:
                    part = expected if regime is None else expected[expected[output.regime_column] == regime]
                    paired = [_pairs(part, t, output, column) for t in tables]
                    absolute, relative, decades = (max(_spread(p)[i] for p in paired) for i in range(3))
                    tolerance = output.tolerance_of(column, regime)
                    holds = all(tolerance.accepts(float(x), float(y)) for p in paired for x, y in p)
                    print(
                        f"| {output.file} | {column} | {regime or '-'} | {absolute:.2g} | {relative:.2g} | "
                        f"{decades:.2g} | {tolerance.describe()}{' (loose)' if tolerance.loose else ''} | "
                        f"{'yes' if holds else 'NO'} |"
                    )


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
