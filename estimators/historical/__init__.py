"""Historical SVD variants: deliberately defective implementations of Arun, Huang & Blostein (1987).

Walker, Shao & Volz (1991) compare their dual-quaternion method with "the SVD algorithm" of Arun et al. in Table 3
and find the same rotation errors but much larger translation errors. With points only and equal weights both
minimise the same cost (docs/design.md, Sec. 3), so a correct SVD gives the same answers; these variants are
candidate defects of a 1991 implementation that could have produced that column, one per module, each a pure
function of moments or arrays that says what it changes and why a program of the time might have had it.

They register under `historical-` names, marked `historical`, points only and unweighted (Arun's method), and
claiming no optimum: `estimators.get` finds them, `estimators.names()` and every default set leave them out
(`estimators.registry.historical_names()`, `rigidbench list --historical`; docs/design.md, Sec. 9).
"""

from . import first_point, float32, no_reflection, transposed, transposed_translation, uncentred  # noqa: F401
