"""The paper's published numbers, read from experiments/published/ (see its README for the source)."""

from pathlib import Path

import pandas as pd

PUBLISHED_DIR = Path(__file__).parent / "published"

# Walker et al. 1991, Sec. 4, on Fig. 4: "about a rate of 1.0 msec/sample" with the math processor.
PAPER_SECONDS_PER_SAMPLE = 1.0e-3
PAPER_TIMING_MACHINE = "Compaq 386/20 with an 80387"


def table3() -> pd.DataFrame:
    return pd.read_csv(PUBLISHED_DIR / "table3.csv")
