"""Discretised distributions of sums of independent terms: a distribution is (offset, masses), bin k holding the
sums whose grid indices add up to offset + k; convolving two adds their terms (docs/design.md, Sec. 15)."""

import numba
import numpy as np

NEGLIGIBLE = 1e-40
"""Bins of a distribution below this fraction of its largest are dropped after each convolution (probabilities
below about 1e-42 read as 0): the support then grows like sqrt(sets), not like sets."""


def trimmed(offset: int, mass: np.ndarray) -> tuple[int, np.ndarray]:
    """The distribution (offset, mass) without its negligible bins at either end."""
    kept = np.flatnonzero(mass >= NEGLIGIBLE * mass.max())
    return offset + int(kept[0]), mass[kept[0] : kept[-1] + 1].copy()


@numba.njit(cache=True)
def convolve(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover (compiled)
    """The full discrete convolution, each output summed in one fixed order. np.convolve hands long sums to BLAS,
    which splits them over as many threads as it is allowed, so its last bits depend on the process (a Dask
    worker runs BLAS on one thread); this loop gives the same bits everywhere."""
    out = np.zeros(len(a) + len(b) - 1)
    for i in range(len(a)):
        weight = a[i]
        for j in range(len(b)):
            out[i + j] += weight * b[j]
    return out
