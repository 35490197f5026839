"""Batched small linear algebra for the quaternion estimators, without one LAPACK call per matrix.

`rotation_quaternion` finds the eigenvector of the largest eigenvalue of symmetric 4x4 matrices the way
Theobald's QCP method does (Theobald 2005, Acta Cryst. A61:478-480): Newton's method on the characteristic
polynomial from an upper bound of the spectrum, then the eigenvector as a column of the adjugate of
(A - lambda I). Problems where that is not accurate (the top eigenvalue is not well separated, or Newton did
not converge) fall back to LAPACK's `eigh`. `polish_rotation` then takes one Newton step on SO(3), which
brings the rotation to the accuracy of an SVD solution.
"""

import numpy as np

NEWTON_ITERATIONS = 30
ADJUGATE_TOLERANCE = 1e-6
"""Fall back to eigh when the adjugate's largest diagonal entry is below this times scale^3, i.e. when the
product of the gaps between the top eigenvalue and the others is that small relative to the spectrum."""

SMALL_BATCH = 24
"""Below this many problems LAPACK's eigh is cheaper than the ~200 array operations of the Newton path."""

_UPPER = [(i, j) for i in range(4) for j in range(i, 4)]


def _symmetric(entries: dict, i: int, j: int) -> np.ndarray:
    return entries[(i, j) if i <= j else (j, i)]


def _minors(m: dict) -> tuple[dict, dict]:
    """The 2x2 minors of rows 0-1 (s) and rows 2-3 (c) of a symmetric 4x4 matrix given by its upper entries."""
    e = lambda i, j: _symmetric(m, i, j)  # noqa: E731
    s = {(a, b): e(0, a) * e(1, b) - e(0, b) * e(1, a) for a in range(4) for b in range(a + 1, 4)}
    c = {(a, b): e(2, a) * e(3, b) - e(2, b) * e(3, a) for a in range(4) for b in range(a + 1, 4)}
    return s, c


def _determinant(m: dict) -> np.ndarray:
    """det by the Laplace expansion along rows 0-1: sum over column pairs of +- s_(ab) c_(complement)."""
    s, c = _minors(m)
    return (
        s[0, 1] * c[2, 3]
        - s[0, 2] * c[1, 3]
        + s[0, 3] * c[1, 2]
        + s[1, 2] * c[0, 3]
        - s[1, 3] * c[0, 2]
        + s[2, 3] * c[0, 1]
    )


def _cofactor_columns(m: dict) -> dict:
    """The adjugate of a symmetric 4x4 matrix given as its ten upper entries, from 2x2 minors (Laplace
    expansion along rows 0-1 and 2-3); returns the ten upper entries of the (symmetric) adjugate."""
    e = lambda i, j: _symmetric(m, i, j)  # noqa: E731
    s, c = _minors(m)
    return {
        (0, 0): e(1, 1) * c[2, 3] - e(1, 2) * c[1, 3] + e(1, 3) * c[1, 2],
        (0, 1): -e(0, 1) * c[2, 3] + e(0, 2) * c[1, 3] - e(0, 3) * c[1, 2],
        (0, 2): e(3, 1) * s[2, 3] - e(3, 2) * s[1, 3] + e(3, 3) * s[1, 2],
        (0, 3): -e(2, 1) * s[2, 3] + e(2, 2) * s[1, 3] - e(2, 3) * s[1, 2],
        (1, 1): e(0, 0) * c[2, 3] - e(0, 2) * c[0, 3] + e(0, 3) * c[0, 2],
        (1, 2): -e(3, 0) * s[2, 3] + e(3, 2) * s[0, 3] - e(3, 3) * s[0, 2],
        (1, 3): e(2, 0) * s[2, 3] - e(2, 2) * s[0, 3] + e(2, 3) * s[0, 2],
        (2, 2): e(3, 0) * s[1, 3] - e(3, 1) * s[0, 3] + e(3, 3) * s[0, 1],
        (2, 3): -e(2, 0) * s[1, 3] + e(2, 1) * s[0, 3] - e(2, 3) * s[0, 1],
        (3, 3): e(2, 0) * s[1, 2] - e(2, 1) * s[0, 2] + e(2, 2) * s[0, 1],
    }


def rotation_quaternion(A: np.ndarray, H: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """The rotation quaternion (scalar last) that is the top eigenvector of A, to SVD accuracy.

    A (..., 4, 4) is the estimator's symmetric matrix (its quaternion scalar first if `scalar_first`), H
    (..., 3, 3) the model-by-measured cross-covariance whose cost it maximises. Small batches take eigh's
    eigenvector, larger ones the Newton-adjugate one; both are polished by `polish_rotation`.
    """
    A = np.asarray(A, dtype=float)
    flat = A.reshape(-1, 4, 4)
    # Eigenvectors do not change with the scale of A; entries of order 1 keep its powers from under- or
    # overflowing (weights that concentrate on one point leave A of order 1e-200).
    flat = flat / np.maximum(np.abs(flat).max(axis=(-2, -1), keepdims=True), np.finfo(float).tiny)
    vector = np.linalg.eigh(flat)[1][..., :, -1] if len(flat) < SMALL_BATCH else _newton_eigenvector(flat)
    if scalar_first:
        vector = np.roll(vector, -1, axis=-1)
    # The polish for every batch size: a single problem is then exactly as accurate as the same one in a batch.
    vector = polish_rotation(vector, np.asarray(H, dtype=float).reshape(-1, 3, 3))
    return _positive_scalar(vector).reshape(*A.shape[:-2], 4)


def _positive_scalar(q: np.ndarray) -> np.ndarray:
    return np.where(q[..., 3:] < 0, -q, q)


def _newton_eigenvector(A: np.ndarray) -> np.ndarray:
    shift = (A[:, 0, 0] + A[:, 1, 1] + A[:, 2, 2] + A[:, 3, 3]) / 4
    m = {(i, j): A[:, i, j] - shift if i == j else A[:, i, j].copy() for i, j in _UPPER}
    e = lambda i, j: _symmetric(m, i, j)  # noqa: E731
    # Power sums of the eigenvalues of traceless M, then its characteristic polynomial
    # l^4 + c2 l^2 + c1 l + c0 by Newton's identities: c2 = -p2 / 2, c1 = -p3 / 3, c0 = det M.
    squared = {(i, j): sum(e(i, k) * e(k, j) for k in range(4)) for i, j in _UPPER}
    p2 = sum(squared[i, i] for i in range(4))
    p3 = sum((1 if i == j else 2) * squared[i, j] * m[i, j] for i, j in _UPPER)
    c2, c1, c0 = -p2 / 2, -p3 / 3, _determinant(m)
    # The largest eigenvalue of a traceless symmetric 4x4 is at most sqrt(3/4 sum l^2); Newton from above
    # converges monotonically to it because the polynomial is convex beyond its largest root.
    lam = np.sqrt(0.75 * p2)
    tolerance = 4 * np.finfo(float).eps * np.sqrt(p2)
    for _ in range(NEWTON_ITERATIONS):
        squared_lam = lam * lam
        value = ((squared_lam + c2) * lam + c1) * lam + c0
        slope = (4 * squared_lam + 2 * c2) * lam + c1
        step = np.divide(value, slope, out=np.zeros_like(value), where=slope > 0)
        lam -= step
        converged = np.abs(step) <= tolerance
        if converged.all():
            break
    for i in range(4):
        m[i, i] = m[i, i] - lam
    adjugate = _cofactor_columns(m)
    # adj(M - l I) = prod_(i != 1) (l_i - l) v v^T: the column with the largest diagonal entry is the best.
    diagonal = np.abs(np.stack([adjugate[i, i] for i in range(4)]))
    best = np.argmax(diagonal, axis=0)
    vector = np.stack([np.choose(best, [_symmetric(adjugate, k, j) for j in range(4)]) for k in range(4)], -1)
    vector /= np.linalg.norm(vector, axis=-1, keepdims=True)
    accurate = converged & (np.take_along_axis(diagonal, best[None], 0)[0] > ADJUGATE_TOLERANCE * p2**1.5)
    if not accurate.all():
        vector[~accurate] = np.linalg.eigh(A[~accurate])[1][..., :, -1]
    return _positive_scalar(vector)


def polish_rotation(r: np.ndarray, H: np.ndarray) -> np.ndarray:
    """One Newton step on SO(3) for maximising tr(R^T H^T), from unit quaternions r (B, 4).

    H (B, 3, 3) is the model-by-measured cross-covariance sum w x0 x^T (plus direction pairs), so the cost is
    E = const - 2 tr(R^T H^T). With R = R0 exp(K(w)) and P = R0^T H^T, the second-order model of tr(R^T H^T)
    is tr P - w.g + w^T (sym P - tr P I) w / 2 with g = (P23 - P32, P31 - P13, P12 - P21), so the step is
    w = (sym P - tr P I)^-1 g, and the result is the quaternion r * [w / 2, 1], normalised. Computed on one
    array per entry, like `_newton_eigenvector`, or on plain floats for a single problem, where numpy's per-call
    cost would dominate; the arithmetic is the same.
    """
    # The step is invariant to scaling H; scaling it to entries of order 1 keeps the 3x3 solve from underflowing.
    H = H / np.maximum(np.abs(H).max(axis=(-2, -1), keepdims=True), np.finfo(float).tiny)
    if len(r) == 1:
        polished = np.array([_newton_step(*r[0].tolist(), H[0].tolist())])
    else:
        polished = np.stack(
            _newton_step(*(r[:, i] for i in range(4)), [[H[:, i, j] for j in range(3)] for i in range(3)]), -1
        )
    return polished / np.linalg.norm(polished, axis=-1, keepdims=True)


def _newton_step(x, y, z, w, h: list) -> list:
    """The Newton step of `polish_rotation` on entries (arrays of a batch, or floats): the unnormalised quaternion."""
    # R0 by eq. 17, entry by entry.
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    R = [
        [ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy)],
        [2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx)],
        [2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz],
    ]
    P = [[R[0][i] * h[j][0] + R[1][i] * h[j][1] + R[2][i] * h[j][2] for j in range(3)] for i in range(3)]
    g = [P[1][2] - P[2][1], P[2][0] - P[0][2], P[0][1] - P[1][0]]
    trace = P[0][0] + P[1][1] + P[2][2]
    S = [[(P[i][j] + P[j][i]) / 2 - (trace if i == j else 0) for j in range(3)] for i in range(3)]
    half = [v / 2 for v in _solve3(S, g)]
    # r * [half; 1] = Q(r) [half; 1] (eq. 15).
    return [
        w * half[0] + x + (y * half[2] - z * half[1]),
        w * half[1] + y + (z * half[0] - x * half[2]),
        w * half[2] + z + (x * half[1] - y * half[0]),
        w - (x * half[0] + y * half[1] + z * half[2]),
    ]


def _solve3(s: list, b: list) -> list:
    """x with S x = b for symmetric 3x3 S given entry by entry, arrays or floats (Cramer's rule); zero where S is
    singular."""
    # adj(S)[i][j], the cofactor of S[j][i], with cyclic indices.
    cof = [
        [
            s[(j + 1) % 3][(i + 1) % 3] * s[(j + 2) % 3][(i + 2) % 3]
            - s[(j + 1) % 3][(i + 2) % 3] * s[(j + 2) % 3][(i + 1) % 3]
            for j in range(3)
        ]
        for i in range(3)
    ]
    det = s[0][0] * cof[0][0] + s[0][1] * cof[1][0] + s[0][2] * cof[2][0]
    if isinstance(det, float):
        inverse_det = 1.0 / det if det != 0 else 0.0
    else:
        inverse_det = np.divide(1.0, det, out=np.zeros_like(det), where=det != 0)
    return [(cof[i][0] * b[0] + cof[i][1] * b[1] + cof[i][2] * b[2]) * inverse_det for i in range(3)]
