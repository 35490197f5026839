"""Each built-in estimator's own solve, compiled, on the moments vector of one problem (`sums`).

Every function is its numpy module's algorithm step for step (the module named in its docstring holds the
equations and their citations), writes the 4x4 transform into T and returns False where it cannot vouch for its
answer; the problem then goes to the numpy path. A fast path never turns one method into another: `arun-svd`
takes an SVD, `horn-orthonormal` the eigen-decomposition of M^T M, the quaternion methods an eigenvector.
Small matrices are filled entry by entry: in compiled code an array temporary costs more than its arithmetic.
"""

import numpy as np
from numba import njit

from ..dualquat import _N_BASIS, _PRODUCT_BASIS
from ..thresholds import POLISH_STEPS, RANK_TWO_RATIO, RESOLVABLE_RATIO
from . import gate, small, sums

RESOLVABLE_MARGIN = 1.001
"""horn-orthonormal's own refusal (l2 <= RESOLVABLE_RATIO l1) is left to the numpy path within this factor: both
paths' eigenvalues of M^T M carry an absolute rounding of a few eps l1, about 1e-5 of the threshold's 1e-10 l1."""


@njit(inline="always")
def _contract(basis, M, transpose) -> np.ndarray:
    """sum_ab M_ab basis[a, b] (M^T with `transpose`): the 4x4 matrices linear in a 3x3 cross-moment
    (`dualquat.product_sum`, Horn's N)."""
    out = np.zeros((4, 4))
    for a in range(3):
        for b in range(3):
            weight = M[b, a] if transpose else M[a, b]
            for i in range(4):
                for j in range(4):
                    out[i, j] += weight * basis[a, b, i, j]
    return out


@njit(inline="always")
def _finish(r, m, T) -> None:
    """T from the rotation quaternion r and the centroids' translation."""
    small.rotation_matrix(r, T)
    _translate(m, T)


@njit
def _polished_top_eigenvector(A, H, scalar_first, r) -> bool:
    """`linalg.rotation_quaternion`: the top eigenvector of A (scalar first if asked), then one Newton step."""
    if not (small.top_eigenvector(A, r) or small.jacobi_top_eigenvector(A, r)):
        return False
    if scalar_first:
        r[0], r[1], r[2], r[3] = r[1], r[2], r[3], r[0]
    small.polish(r, H)
    return True


@njit
def dq(m, H, T) -> bool:
    """`estimators.dq`: Steps 1-4 of Walker, Shao & Volz (eqs. 35-47)."""
    share, beta_sum = m[sums.POINT_SHARE], 4 * m[sums.WEIGHT]
    # Eq. 35: C1 = -2 sum Q(p~)^T W(p0) over the model-by-measured cross-moment (`dualquat.product_sum`).
    moment = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            moment[i, j] = share * m[sums.CROSS + 3 * i + j] + m[sums.DIRECTION_CROSS + 3 * i + j]
    A = _contract(_PRODUCT_BASIS, moment, True)  # -C1 / 2
    inverse_C2_sym = 1 / (2 * beta_sum)  # eq. 36
    # Eq. 37: C3 = 4 (W([sum b p0; 0]) - Q([sum b p~; 0])) = 4 [[-K(u), v], [-v^T, 0]], u = sum0 + sum, v = sum0 - sum.
    C3 = np.zeros((4, 4))
    u0 = m[sums.MODEL_SUM] + m[sums.MEASURED_SUM]
    u1 = m[sums.MODEL_SUM + 1] + m[sums.MEASURED_SUM + 1]
    u2 = m[sums.MODEL_SUM + 2] + m[sums.MEASURED_SUM + 2]
    C3[0, 1], C3[0, 2], C3[1, 0], C3[1, 2], C3[2, 0], C3[2, 1] = 4 * u2, -4 * u1, -4 * u2, 4 * u0, 4 * u1, -4 * u0
    for k in range(3):
        difference = 4 * (m[sums.MODEL_SUM + k] - m[sums.MEASURED_SUM + k])
        C3[k, 3], C3[3, k] = difference, -difference
    # Eq. 47: A = (share C3^T (C2 + C2^T)^-1 C3 - C1 - C1^T) / 2, its upper triangle (all the solve reads).
    for i in range(4):
        for j in range(i, 4):
            product = 0.0
            for k in range(4):
                product += C3[k, i] * (inverse_C2_sym * C3[k, j])
            A[i, j] = 0.5 * (share * product) + (A[i, j] + A[j, i])
    r = np.empty(4)
    if not _polished_top_eigenvector(A, H, False, r):  # eqs. 46, 50, polished
        return False
    # Eq. 45: s = -(C2 + C2^T)^-1 C3 r; eqs. 17-20: R and t = 2 (W(r)^T s)[:3], in the scaled frames.
    s = np.empty(4)
    for i in range(4):
        s[i] = -(inverse_C2_sym * (C3[i, 0] * r[0] + C3[i, 1] * r[1] + C3[i, 2] * r[2] + C3[i, 3] * r[3]))
    small.rotation_matrix(r, T)
    x, y, z, w = r[0], r[1], r[2], r[3]
    scaled = (
        2 * (w * s[0] - z * s[1] + y * s[2] - x * s[3]),  # W(r)^T s, row by row
        2 * (z * s[0] + w * s[1] - x * s[2] - y * s[3]),
        2 * (-y * s[0] + x * s[1] + w * s[2] - z * s[3]),
    )
    for i in range(3):
        t = m[sums.SCALE] * scaled[i] + m[sums.MEASURED_ORIGIN + i]
        for k in range(3):
            t -= T[i, k] * m[sums.MODEL_ORIGIN + k]
        T[i, 3] = t
    T[3, 0] = T[3, 1] = T[3, 2] = 0.0
    T[3, 3] = 1.0
    return True


@njit(inline="always")
def _rotation_from_eigenvector(A, H, scalar_first, m, T) -> bool:
    """T from the polished top eigenvector of A and the centroids' translation."""
    r = np.empty(4)
    if not _polished_top_eigenvector(A, H, scalar_first, r):
        return False
    _finish(r, m, T)
    return True


@njit
def horn_quaternion(m, H, T) -> bool:
    """`estimators.horn_quaternion`: the top eigenvector of Horn's N (scalar first)."""
    return _rotation_from_eigenvector(_contract(_N_BASIS, H, False), H, True, m, T)


@njit
def faugeras_hebert(m, H, T) -> bool:
    """`estimators.faugeras_hebert`: the rotation from the directions if they fix it precisely, else from the points
    if they do; anything near either threshold, and imprecise sets, are left to the numpy path."""
    features = m[sums.FEATURES]
    used = sums.direction_cross(m)  # the cross-moment the rotation comes from (H is the joint one)
    rounding, gap = gate.rounding_and_gap(used, features, m[sums.DIRECTION_WEIGHT])
    if not gate.clearly_well_determined(rounding, gap):
        if not gate.clearly_unusable(rounding, gap):
            return False
        used = sums.centred_cross(m)
        rounding, gap = gate.rounding_and_gap(used, features, sums.cross_magnitude(m) - m[sums.DIRECTION_WEIGHT])
        if not gate.clearly_well_determined(rounding, gap):
            return False
    return _rotation_from_eigenvector(_contract(_PRODUCT_BASIS, used, True), used, False, m, T)


@njit
def arun_svd(m, H, T) -> bool:
    """`estimators.arun_svd`: R = V diag(1, 1, d) U^T from the SVD of H.

    With the third column of U taken as u1 x u2 (det U = 1), Umeyama's d = sign det(V U^T) is det V, and the
    answer does not depend on a third singular vector that rounding decides when s3 is small.
    """
    U, s, V = np.empty((3, 3)), np.empty(3), np.empty((3, 3))
    small.svd3(H, U, s, V)
    if not s[1] > 0:
        return False
    U[0, 2] = U[1, 0] * U[2, 1] - U[2, 0] * U[1, 1]
    U[1, 2] = U[2, 0] * U[0, 1] - U[0, 0] * U[2, 1]
    U[2, 2] = U[0, 0] * U[1, 1] - U[1, 0] * U[0, 1]
    d = small.det3(V)
    for i in range(3):
        for j in range(3):
            T[i, j] = V[i, 0] * U[j, 0] + V[i, 1] * U[j, 1] + d * V[i, 2] * U[j, 2]
    _translate(m, T)
    return True


@njit(inline="always")
def _translate(m, T) -> None:
    """The translation t = c - R c0 (`Moments.translation`) and the bottom row of T, for the rotation in T."""
    w, scale = m[sums.WEIGHT], m[sums.SCALE]
    for i in range(3):
        t = m[sums.MEASURED_ORIGIN + i] + scale * m[sums.MEASURED_SUM + i] / w
        for k in range(3):
            t -= T[i, k] * (m[sums.MODEL_ORIGIN + k] + scale * m[sums.MODEL_SUM + k] / w)
        T[i, 3] = t
    T[3, 0] = T[3, 1] = T[3, 2] = 0.0
    T[3, 3] = 1.0


@njit
def horn_orthonormal(m, H, T) -> bool:
    """`estimators.horn_orthonormal`: R = M (M^T M)^(-1/2), the rank-two form where M is near singular, polished."""
    inverse = 1 / max(small.max_abs(H), small.TINY)
    MtM = np.empty((3, 3))  # M = H^T scaled, so M^T M = H H^T scaled
    for i in range(3):
        for j in range(3):
            MtM[i, j] = (H[i, 0] * H[j, 0] + H[i, 1] * H[j, 1] + H[i, 2] * H[j, 2]) * (inverse * inverse)
    values, U = np.empty(3), np.empty((3, 3))
    small.symmetric_eigen3(MtM, values, U)
    if values[1] <= RESOLVABLE_MARGIN * RESOLVABLE_RATIO * values[0]:
        return False  # the method's own refusal, or close to it: the numpy path decides
    columns = np.empty((3, 3))  # R u_j = M u_j / |M u_j|
    for j in range(3):
        for i in range(3):
            columns[i, j] = H[0, i] * U[0, j] + H[1, i] * U[1, j] + H[2, i] * U[2, j]
        root = np.sqrt(columns[0, j] ** 2 + columns[1, j] ** 2 + columns[2, j] ** 2)
        for i in range(3):
            columns[i, j] /= max(root, small.TINY)
    if not (values[2] > RANK_TWO_RATIO * values[0] and small.det3(H) > 0):  # rank-two form: third columns crossed
        for M in (U, columns):
            M[0, 2] = M[1, 0] * M[2, 1] - M[2, 0] * M[1, 1]
            M[1, 2] = M[2, 0] * M[0, 1] - M[0, 0] * M[2, 1]
            M[2, 2] = M[0, 0] * M[1, 1] - M[1, 0] * M[0, 1]
    for i in range(3):
        for j in range(3):
            T[i, j] = columns[i, 0] * U[j, 0] + columns[i, 1] * U[j, 1] + columns[i, 2] * U[j, 2]
    r = np.empty(4)
    small.rotation_to_quaternion(T, r)
    for _ in range(POLISH_STEPS):
        small.polish(r, H)
    _finish(r, m, T)
    return True
