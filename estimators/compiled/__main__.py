"""`python -m estimators.compiled`: compile (or load) every kernel, so that later calls start fast; prints how long
that took. `make setup` runs it."""

import time

start = time.perf_counter()
from . import cache, warm  # noqa: E402

loaded = warm()
print(f"compiled kernels ready in {time.perf_counter() - start:.1f} s ({loaded}; cache: {cache.directory()})")
