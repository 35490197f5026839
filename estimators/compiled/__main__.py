"""`python -m rigidbench.estimators.compiled`: compile (or load) every kernel, so that later calls start fast; prints
how long that took. `make setup` runs it."""

from . import PREPARE_SECONDS, cache, warm  # importing the package compiles or loads the kernels

print(f"compiled kernels ready in {PREPARE_SECONDS:.1f} s ({warm()}; cache: {cache.directory()})")
