"""The compiled path of the built-in estimators (numba): the whole estimate in one kernel call per batch.

Importing this package loads nothing: it names the methods that have a kernel (`METHODS`), and
`compiled.entry.load()` compiles or loads the kernels on first use (`estimators.backend` calls it). The kernel
leaves to the numpy path, the reference implementation, every problem it cannot vouch for (invalid or extreme input,
a problem near a conditioning threshold, an eigenvalue not well separated: see `sums`, `gate` and `solvers`); the
`outcome.Outcome` of a call says which, and the numpy path answers those with the same errors, warnings and results
as without the kernel.

docs/design.md, Sec. 13 describes the path; tests/test_compiled.py holds it to the numpy path.
"""

METHODS = ("dq", "horn-quaternion", "faugeras-hebert", "arun-svd", "horn-orthonormal")
"""The built-ins with a compiled solve (`solvers`), by their kernel index (`driver._solve`)."""
