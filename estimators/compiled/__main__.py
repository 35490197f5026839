"""`python -m rigidbench.estimators.compiled`: compile (or load) every kernel, so that later calls start fast; prints
how long that took. `make setup` runs it."""

from . import cache
from .entry import load

kernels = load()
print(f"compiled kernels ready in {kernels.prepare_seconds:.1f} s ({kernels.warm()}; cache: {cache.directory()})")
