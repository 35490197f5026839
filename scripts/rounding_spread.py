"""How far rounding moves each committed result column between platforms: the measurement behind the tolerances.

    scripts/rounding-spread.sh DIR          # regenerate everything under each platform variant into DIR/<variant>
    .venv/bin/python scripts/rounding_spread.py results DIR/*   # the spread of every column against results/

For each table, column and row regime (where the table has one), prints the largest absolute and relative
difference and the largest ratio in decades between the first folder and any other, with the tolerance the config
declares and whether it holds: set a tolerance from the measured spread with a margin, and write both beside it.
"""

import math
import sys
from pathlib import Path

import pandas as pd

from rigidbench.experiments.config import all_configs


def _spread(expected: pd.DataFrame, actual: pd.DataFrame, keys: list[str], column: str) -> tuple[float, float, float]:
    merged = expected.merge(actual, on=keys, suffixes=("_e", "_a"))
    e, a = merged[f"{column}_e"].astype(float), merged[f"{column}_a"].astype(float)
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
                    measured = [_spread(part, t, output.identifiers, column) for t in tables]
                    absolute, relative, decades = (max(m[i] for m in measured) for i in range(3))
                    tolerance = output.tolerance_of(column, regime)
                    holds = all(
                        tolerance.accepts(float(x), float(y))
                        for t in tables
                        for x, y in part.merge(t, on=output.identifiers, suffixes=("_e", "_a"))[
                            [f"{column}_e", f"{column}_a"]
                        ].itertuples(index=False)
                    )
                    print(
                        f"| {output.file} | {column} | {regime or '-'} | {absolute:.2g} | {relative:.2g} | "
                        f"{decades:.2g} | {tolerance.describe()}{' (loose)' if tolerance.loose else ''} | "
                        f"{'yes' if holds else 'NO'} |"
                    )


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
