"""Numbers both implementations of a built-in use (docs/design.md, Sec. 13): its numpy module, the reference, and
its compiled kernel (`compiled/solvers.py`) read them from here, so neither imports the other.

This module imports nothing: the kernels' cache hashes it whole (`compiled/cache.py`).
"""

RANK_TWO_RATIO = 1e-4
"""horn-orthonormal: below this l3 / l1 the third column of M S^-1 would point wrong by more than about 100 eps."""

POLISH_STEPS = 2
"""horn-orthonormal: Newton converges quadratically from R's error of about eps l1 / l2 (at most 2e-6 above
RESOLVABLE_RATIO): two steps reach the rounding floor."""

RESOLVABLE_RATIO = 1e-10
"""horn-orthonormal: below this l2 / l1 eigh of M^T M cannot resolve u2 to better than about 1e-6 rad
(eps l1 / l2): the method itself cannot solve the problem, even where the data determine it, so it refuses."""
