"""Compiled small linear algebra for one problem at a time: 3x3 and 4x4 matrices as plain arrays, no LAPACK.

The same algorithms as the numpy path (`estimators.linalg`), written for numba: the top eigenvector of a symmetric
4x4 matrix by Newton's method on its characteristic polynomial and a column of the adjugate (Theobald 2005), the
Newton step on SO(3) that polishes a rotation, and, for the methods that need them, Jacobi's methods: a one-sided
Jacobi SVD of a 3x3 matrix (Hestenes 1958; Demmel & Veselic 1992, which is also what makes it accurate) and the
cyclic Jacobi eigen-decomposition of a symmetric 3x3 one. Functions return False where they cannot vouch for
their answer, and the caller then leaves the problem to the numpy path.
"""

import math

import numpy as np
from numba import njit

from .. import linalg

EPS = 2.220446049250313e-16
TINY = 2.2250738585072014e-308
JACOBI_SWEEPS = 30
"""Jacobi's methods converge quadratically; 3x3 matrices need about five sweeps, thirty is a safety bound."""


@njit(inline="always")
def max_abs(A: np.ndarray) -> float:
    largest = 0.0
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            largest = max(largest, abs(A[i, j]))
    return largest


@njit(inline="always")
def product(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B for small matrices, in loops: numba's `@` would call BLAS, whose per-call cost exceeds the work."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            for j in range(B.shape[1]):
                out[i, j] += A[i, k] * B[k, j]
    return out


@njit(inline="always")
def det3(h: np.ndarray) -> float:
    """det by cofactors along the first row, as `conditioning.determinant`."""
    return (
        h[0, 0] * (h[1, 1] * h[2, 2] - h[1, 2] * h[2, 1])
        - h[0, 1] * (h[1, 0] * h[2, 2] - h[1, 2] * h[2, 0])
        + h[0, 2] * (h[1, 0] * h[2, 1] - h[1, 1] * h[2, 0])
    )


@njit
def top_eigenvector(A: np.ndarray, out: np.ndarray) -> bool:
    """The unit eigenvector of the largest eigenvalue of symmetric 4x4 A (upper triangle read), as
    `linalg._newton_eigenvector`, entry by entry: Newton from above on the characteristic polynomial of the scaled,
    traceless A, then the column of adj(A - lambda I) with the largest diagonal entry. False where that is not
    accurate (the top eigenvalue not well separated, or Newton not converged)."""
    inverse = 1 / max(max_abs(A), TINY)
    shift = (A[0, 0] + A[1, 1] + A[2, 2] + A[3, 3]) * inverse / 4
    m00, m11 = A[0, 0] * inverse - shift, A[1, 1] * inverse - shift
    m22, m33 = A[2, 2] * inverse - shift, A[3, 3] * inverse - shift
    m01, m02, m03 = A[0, 1] * inverse, A[0, 2] * inverse, A[0, 3] * inverse
    m12, m13, m23 = A[1, 2] * inverse, A[1, 3] * inverse, A[2, 3] * inverse
    # Power sums p2 = tr M^2, p3 = tr M^3 of the traceless M; then l^4 + c2 l^2 + c1 l + c0 (Newton's identities).
    q00 = m00 * m00 + m01 * m01 + m02 * m02 + m03 * m03
    q11 = m01 * m01 + m11 * m11 + m12 * m12 + m13 * m13
    q22 = m02 * m02 + m12 * m12 + m22 * m22 + m23 * m23
    q33 = m03 * m03 + m13 * m13 + m23 * m23 + m33 * m33
    q01 = m00 * m01 + m01 * m11 + m02 * m12 + m03 * m13
    q02 = m00 * m02 + m01 * m12 + m02 * m22 + m03 * m23
    q03 = m00 * m03 + m01 * m13 + m02 * m23 + m03 * m33
    q12 = m01 * m02 + m11 * m12 + m12 * m22 + m13 * m23
    q13 = m01 * m03 + m11 * m13 + m12 * m23 + m13 * m33
    q23 = m02 * m03 + m12 * m13 + m22 * m23 + m23 * m33
    p2 = q00 + q11 + q22 + q33
    p3 = (
        q00 * m00
        + q11 * m11
        + q22 * m22
        + q33 * m33
        + 2 * (q01 * m01 + q02 * m02 + q03 * m03 + q12 * m12 + q13 * m13 + q23 * m23)
    )
    c2, c1 = -p2 / 2, -p3 / 3
    c0 = _det4(m00, m01, m02, m03, m11, m12, m13, m22, m23, m33)
    lam = math.sqrt(0.75 * p2)
    tolerance = 4 * EPS * math.sqrt(p2)
    converged = False
    for _ in range(linalg.NEWTON_ITERATIONS):
        squared_lam = lam * lam
        value = ((squared_lam + c2) * lam + c1) * lam + c0
        slope = (4 * squared_lam + 2 * c2) * lam + c1
        step = value / slope if slope > 0 else 0.0
        lam -= step
        if abs(step) <= tolerance:
            converged = True
            break
    diagonal = _adjugate_column(m00 - lam, m01, m02, m03, m11 - lam, m12, m13, m22 - lam, m23, m33 - lam, out)
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    if not (converged and diagonal > linalg.ADJUGATE_TOLERANCE * p2**1.5 and norm > 0):
        return False
    for i in range(4):
        out[i] /= norm
    return True


@njit
def jacobi_top_eigenvector(A: np.ndarray, out: np.ndarray) -> bool:
    """The unit eigenvector of the largest eigenvalue of symmetric 4x4 A (upper triangle read) by cyclic Jacobi
    rotations on A scaled to entries of order 1: the fallback where Newton's is not accurate, as `eigh` is for
    `linalg`. Jacobi is accurate to eps ||A|| / gap for any spectrum; False only if it has not converged."""
    inverse = 1 / max(max_abs(A), TINY)
    S, V = np.empty((4, 4)), np.zeros((4, 4))
    for i in range(4):
        V[i, i] = 1.0
        for j in range(i, 4):
            S[i, j] = S[j, i] = A[i, j] * inverse
    converged = False
    for _ in range(JACOBI_SWEEPS):
        off, total = 0.0, 0.0
        for i in range(4):
            total += S[i, i] * S[i, i]
            for j in range(i + 1, 4):
                off += S[i, j] * S[i, j]
        if off <= (EPS * EPS / 4) * (total + 2 * off):
            converged = True
            break
        for p in range(3):
            for q in range(p + 1, 4):
                if S[p, q] == 0:
                    continue
                c, s = _jacobi_rotation(S[p, p], S[q, q], S[p, q])
                for k in range(4):  # S <- S J, then J^T S
                    skp, skq = S[k, p], S[k, q]
                    S[k, p], S[k, q] = c * skp - s * skq, s * skp + c * skq
                for k in range(4):
                    spk, sqk = S[p, k], S[q, k]
                    S[p, k], S[q, k] = c * spk - s * sqk, s * spk + c * sqk
                S[p, q] = S[q, p] = 0.0
                for k in range(4):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    top = 0
    for i in range(1, 4):
        if S[i, i] > S[top, top]:
            top = i
    for i in range(4):
        out[i] = V[i, top]
    return converged


@njit(inline="always")
def _minors(e00, e01, e02, e03, e11, e12, e13, e22, e23, e33):
    """The 2x2 minors of rows 0-1 (s_ab) and rows 2-3 (c_ab) of a symmetric 4x4 matrix, as `linalg._minors`."""
    s = (
        e00 * e11 - e01 * e01,
        e00 * e12 - e02 * e01,
        e00 * e13 - e03 * e01,
        e01 * e12 - e02 * e11,
        e01 * e13 - e03 * e11,
        e02 * e13 - e03 * e12,
    )
    c = (
        e02 * e13 - e12 * e03,
        e02 * e23 - e22 * e03,
        e02 * e33 - e23 * e03,
        e12 * e23 - e22 * e13,
        e12 * e33 - e23 * e13,
        e22 * e33 - e23 * e23,
    )
    return s, c


@njit(inline="always")
def _det4(e00, e01, e02, e03, e11, e12, e13, e22, e23, e33) -> float:
    """det of a symmetric 4x4 matrix by the Laplace expansion along rows 0-1, as `linalg._determinant`."""
    (s01, s02, s03, s12, s13, s23), (c01, c02, c03, c12, c13, c23) = _minors(
        e00, e01, e02, e03, e11, e12, e13, e22, e23, e33
    )
    return s01 * c23 - s02 * c13 + s03 * c12 + s12 * c03 - s13 * c02 + s23 * c01


@njit(inline="always")
def _adjugate_column(e00, e01, e02, e03, e11, e12, e13, e22, e23, e33, out) -> float:
    """The column of the adjugate of a symmetric 4x4 matrix (upper entries) with the largest diagonal entry, into
    `out`, as `linalg._cofactor_columns`; returns the absolute value of that diagonal entry."""
    (s01, s02, s03, s12, s13, s23), (_, c02, c03, c12, c13, c23) = _minors(
        e00, e01, e02, e03, e11, e12, e13, e22, e23, e33
    )
    a00 = e11 * c23 - e12 * c13 + e13 * c12
    a01 = -e01 * c23 + e02 * c13 - e03 * c12
    a02 = e13 * s23 - e23 * s13 + e33 * s12
    a03 = -e12 * s23 + e22 * s13 - e23 * s12
    a11 = e00 * c23 - e02 * c03 + e03 * c02
    a12 = -e03 * s23 + e23 * s03 - e33 * s02
    a13 = e02 * s23 - e22 * s03 + e23 * s02
    a22 = e03 * s13 - e13 * s03 + e33 * s01
    a23 = -e02 * s13 + e12 * s03 - e23 * s01
    a33 = e02 * s12 - e12 * s02 + e22 * s01
    d0, d1, d2, d3 = abs(a00), abs(a11), abs(a22), abs(a33)
    if d0 >= d1 and d0 >= d2 and d0 >= d3:
        out[0], out[1], out[2], out[3] = a00, a01, a02, a03
        return d0
    if d1 >= d2 and d1 >= d3:
        out[0], out[1], out[2], out[3] = a01, a11, a12, a13
        return d1
    if d2 >= d3:
        out[0], out[1], out[2], out[3] = a02, a12, a22, a23
        return d2
    out[0], out[1], out[2], out[3] = a03, a13, a23, a33
    return d3


@njit(inline="always")
def rotation_matrix(r: np.ndarray, R: np.ndarray) -> None:
    """Eq. 17 for a unit quaternion r (scalar last)."""
    x, y, z, w = r[0], r[1], r[2], r[3]
    R[0, 0], R[0, 1], R[0, 2] = w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z


@njit
def rotation_to_quaternion(R: np.ndarray, r: np.ndarray) -> None:
    """The unit quaternion of a rotation matrix by Shepperd's pivot, as `dualquat.rotation_to_quaternion`: the row
    of 4 r_i r_j whose diagonal entry 4 r_i^2 is largest, divided by 2 |r_i|, with r4 >= 0."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    sx, sy, sz = R[1, 2] + R[2, 1], R[0, 2] + R[2, 0], R[0, 1] + R[1, 0]  # 4 r_y r_z, 4 r_x r_z, 4 r_x r_y
    ax, ay, az = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]  # 4 r4 r_x, 4 r4 r_y, 4 r4 r_z
    diagonal = (1 + 2 * R[0, 0] - trace, 1 + 2 * R[1, 1] - trace, 1 + 2 * R[2, 2] - trace, 1 + trace)
    pivot = 0
    for i in range(1, 4):
        if diagonal[i] > diagonal[pivot]:
            pivot = i
    if pivot == 0:
        row = (diagonal[0], sz, sy, ax)
    elif pivot == 1:
        row = (sz, diagonal[1], sx, ay)
    elif pivot == 2:
        row = (sy, sx, diagonal[2], az)
    else:
        row = (ax, ay, az, diagonal[3])
    root = 2 * math.sqrt(diagonal[pivot])
    sign = -1.0 if row[3] < 0 else 1.0
    for j in range(4):
        r[j] = sign * row[j] / root


@njit
def polish(r: np.ndarray, H: np.ndarray) -> None:
    """One Newton step on SO(3) for maximising tr(R^T H^T), in place on the unit quaternion r, as
    `linalg.polish_rotation` (whose docstring derives it), entry by entry; r stays unit, with r4 >= 0."""
    inverse = 1 / max(max_abs(H), TINY)
    x, y, z, w = r[0], r[1], r[2], r[3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    R00, R01, R02 = ww + xx - yy - zz, 2 * (xy - wz), 2 * (xz + wy)
    R10, R11, R12 = 2 * (xy + wz), ww - xx + yy - zz, 2 * (yz - wx)
    R20, R21, R22 = 2 * (xz - wy), 2 * (yz + wx), ww - xx - yy + zz
    # P = R^T H^T, with H scaled to entries of order 1.
    h = H
    P00 = (R00 * h[0, 0] + R10 * h[0, 1] + R20 * h[0, 2]) * inverse
    P01 = (R00 * h[1, 0] + R10 * h[1, 1] + R20 * h[1, 2]) * inverse
    P02 = (R00 * h[2, 0] + R10 * h[2, 1] + R20 * h[2, 2]) * inverse
    P10 = (R01 * h[0, 0] + R11 * h[0, 1] + R21 * h[0, 2]) * inverse
    P11 = (R01 * h[1, 0] + R11 * h[1, 1] + R21 * h[1, 2]) * inverse
    P12 = (R01 * h[2, 0] + R11 * h[2, 1] + R21 * h[2, 2]) * inverse
    P20 = (R02 * h[0, 0] + R12 * h[0, 1] + R22 * h[0, 2]) * inverse
    P21 = (R02 * h[1, 0] + R12 * h[1, 1] + R22 * h[1, 2]) * inverse
    P22 = (R02 * h[2, 0] + R12 * h[2, 1] + R22 * h[2, 2]) * inverse
    g0, g1, g2 = P12 - P21, P20 - P02, P01 - P10
    trace = P00 + P11 + P22
    S00, S11, S22 = P00 - trace, P11 - trace, P22 - trace
    S01, S02, S12 = (P01 + P10) / 2, (P02 + P20) / 2, (P12 + P21) / 2
    # Cramer's rule for S half = g / 2 (S symmetric), zero where S is singular (`linalg._solve3`).
    C00, C01, C02 = S11 * S22 - S12 * S12, S02 * S12 - S01 * S22, S01 * S12 - S02 * S11
    C11, C12, C22 = S00 * S22 - S02 * S02, S01 * S02 - S00 * S12, S00 * S11 - S01 * S01
    det = S00 * C00 + S01 * C01 + S02 * C02
    scale = 0.5 / det if det != 0 else 0.0
    h0 = (C00 * g0 + C01 * g1 + C02 * g2) * scale
    h1 = (C01 * g0 + C11 * g1 + C12 * g2) * scale
    h2 = (C02 * g0 + C12 * g1 + C22 * g2) * scale
    # r * [half; 1] = Q(r) [half; 1] (eq. 15).
    r[0] = w * h0 + x + (y * h2 - z * h1)
    r[1] = w * h1 + y + (z * h0 - x * h2)
    r[2] = w * h2 + z + (x * h1 - y * h0)
    r[3] = w - (x * h0 + y * h1 + z * h2)
    normalize_quaternion(r)


@njit(inline="always")
def normalize_quaternion(r: np.ndarray) -> None:
    """r / |r| with r4 >= 0 (r and -r are the same rotation)."""
    norm = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2 + r[3] ** 2)
    if r[3] < 0:
        norm = -norm
    for i in range(4):
        r[i] /= norm


@njit(inline="always")
def _jacobi_rotation(alpha: float, beta: float, gamma: float) -> tuple[float, float]:
    """(c, s) of the plane rotation [[c, s], [-s, c]] that diagonalises [[alpha, gamma], [gamma, beta]] by the
    smaller angle: t = s / c solves t^2 + 2 zeta t - 1 = 0."""
    zeta = (beta - alpha) / (2 * gamma)
    if abs(zeta) > 1e150:  # zeta^2 would overflow; t = 1 / (2 zeta) to rounding
        t = 1 / (2 * zeta)
    else:
        t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1 + zeta * zeta))
    c = 1 / math.sqrt(1 + t * t)
    return c, c * t


@njit
def svd3(H: np.ndarray, U: np.ndarray, s: np.ndarray, V: np.ndarray) -> None:
    """H = U diag(s) V^T with s descending, by one-sided Jacobi: plane rotations on the right make the columns of
    H V orthogonal; their lengths are s and their directions U. A column of length zero leaves its U column zero:
    callers use the first two columns and take the third as their cross product. H is scaled to entries of order
    1 first, so that no product of its entries underflows."""
    scale = max(max_abs(H), TINY)
    B = U  # the columns of H V, rotated in place, then normalised into U
    for i in range(3):
        for j in range(3):
            B[i, j] = H[i, j] / scale
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for p, q in ((0, 1), (0, 2), (1, 2)):
            alpha = B[0, p] * B[0, p] + B[1, p] * B[1, p] + B[2, p] * B[2, p]
            beta = B[0, q] * B[0, q] + B[1, q] * B[1, q] + B[2, q] * B[2, q]
            gamma = B[0, p] * B[0, q] + B[1, p] * B[1, q] + B[2, p] * B[2, q]
            if gamma * gamma <= (EPS * EPS) * alpha * beta:  # orthogonal to rounding (and zero columns)
                continue
            rotated = True
            c, sine = _jacobi_rotation(alpha, beta, gamma)
            _rotate_columns(B, p, q, c, sine)
            _rotate_columns(V, p, q, c, sine)
        if not rotated:
            break
    lengths = (
        math.sqrt(B[0, 0] ** 2 + B[1, 0] ** 2 + B[2, 0] ** 2),
        math.sqrt(B[0, 1] ** 2 + B[1, 1] ** 2 + B[2, 1] ** 2),
        math.sqrt(B[0, 2] ** 2 + B[1, 2] ** 2 + B[2, 2] ** 2),
    )
    order = _descending(lengths[0], lengths[1], lengths[2])
    for j in range(3):
        inverse = 1 / lengths[j] if lengths[j] > 0 else 0.0
        for k in range(3):
            B[k, j] *= inverse
    _permute_columns(U, order)
    _permute_columns(V, order)
    for rank in range(3):
        s[rank] = lengths[order[rank]] * scale


@njit(inline="always")
def _permute_columns(M: np.ndarray, order: tuple[int, int, int]) -> None:
    """Column `rank` of M becomes its column order[rank]."""
    columns = (M[0, 0], M[1, 0], M[2, 0], M[0, 1], M[1, 1], M[2, 1], M[0, 2], M[1, 2], M[2, 2])
    for rank in range(3):
        for k in range(3):
            M[k, rank] = columns[3 * order[rank] + k]


@njit(inline="always")
def _descending(a: float, b: float, c: float) -> tuple[int, int, int]:
    """The indices of (a, b, c) in descending order of value (stable)."""
    if a >= b:
        if b >= c:
            return 0, 1, 2
        return (0, 2, 1) if a >= c else (2, 0, 1)
    if a >= c:
        return 1, 0, 2
    return (1, 2, 0) if b >= c else (2, 1, 0)


@njit
def symmetric_eigen3(S: np.ndarray, values: np.ndarray, vectors: np.ndarray) -> None:
    """S = vectors diag(values) vectors^T for symmetric 3x3 S, values descending, by cyclic Jacobi rotations
    (the updates of Numerical Recipes' `jacobi`: A_pp -= t A_pq, A_qq += t A_pq, A_pq = 0, the rest rotated)."""
    a00, a11, a22, a01, a02, a12 = S[0, 0], S[1, 1], S[2, 2], S[0, 1], S[0, 2], S[1, 2]
    vectors[:, :] = 0.0
    for i in range(3):
        vectors[i, i] = 1.0
    for _ in range(JACOBI_SWEEPS):
        if a01 * a01 + a02 * a02 + a12 * a12 <= (EPS * EPS / 4) * (a00 * a00 + a11 * a11 + a22 * a22):
            break
        if a01 != 0:  # plane (0, 1), the other index 2
            a00, a11, a02, a12, c, s = _eliminate(a00, a11, a01, a02, a12)
            a01 = 0.0
            _rotate_columns(vectors, 0, 1, c, s)
        if a02 != 0:  # plane (0, 2), the other index 1
            a00, a22, a01, a12, c, s = _eliminate(a00, a22, a02, a01, a12)
            a02 = 0.0
            _rotate_columns(vectors, 0, 2, c, s)
        if a12 != 0:  # plane (1, 2), the other index 0
            a11, a22, a01, a02, c, s = _eliminate(a11, a22, a12, a01, a02)
            a12 = 0.0
            _rotate_columns(vectors, 1, 2, c, s)
    order = _descending(a00, a11, a22)
    diagonal = (a00, a11, a22)
    _permute_columns(vectors, order)
    for rank in range(3):
        values[rank] = diagonal[order[rank]]


@njit(inline="always")
def _eliminate(app: float, aqq: float, apq: float, arp: float, arq: float) -> tuple:
    """One Jacobi rotation zeroing a_pq of a symmetric 3x3 (r the third index): the new a_pp, a_qq, a_rp, a_rq
    and the rotation's (c, s)."""
    c, s = _jacobi_rotation(app, aqq, apq)
    t = s / c
    return app - t * apq, aqq + t * apq, c * arp - s * arq, s * arp + c * arq, c, s


@njit(inline="always")
def _rotate_columns(M: np.ndarray, p: int, q: int, c: float, s: float) -> None:
    """M <- M J for the plane rotation J with columns p' = c p - s q, q' = s p + c q."""
    for k in range(3):
        mp, mq = M[k, p], M[k, q]
        M[k, p], M[k, q] = c * mp - s * mq, s * mp + c * mq


@njit(inline="always")
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
