"""Dual-quaternion algebra of Walker, Shao & Volz (1991), in the paper's scalar-last convention.

A location is the dual quaternion q = r + eps s with r, s real quaternions [q1, q2, q3, q4], q4 the scalar,
subject to r^T r = 1 (eq. 13) and r^T s = 0 (eq. 14). Every function takes leading batch dimensions.
"""

import numpy as np

from .errors import InvalidInputError, batch_location

UNIT_TOLERANCE = 1e-9
"""How far |r| may be from 1, and r^T s from 0 (relative to |s|), before a dual quaternion is rejected."""

PURE_TRANSLATION_SIN = 1e-12
"""Below this sin(theta / 2) the screw of eqs. 70-75 degenerates to a pure translation (theta = 0)."""


def K(v: np.ndarray) -> np.ndarray:
    """The skew-symmetric matrix of eq. 5: K(v) w = v x w, for v of shape (..., 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _quaternion_matrix(r: np.ndarray, sign: int) -> np.ndarray:
    r = np.asarray(r, dtype=float)
    vector, scalar = r[..., :3], r[..., 3]
    out = np.empty((*r.shape[:-1], 4, 4))
    out[..., :3, :3] = scalar[..., None, None] * np.eye(3) + sign * K(vector)
    out[..., :3, 3] = vector
    out[..., 3, :3] = -vector
    out[..., 3, 3] = scalar
    return out


def Q(r: np.ndarray) -> np.ndarray:
    """Eq. 15: Q(r) = [[r4 I + K(r), r], [-r^T, r4]], so that Q(a) b = a * b (quaternion product)."""
    return _quaternion_matrix(r, +1)


def W(r: np.ndarray) -> np.ndarray:
    """Eq. 16: W(r) = [[r4 I - K(r), r], [-r^T, r4]], so that W(a) b = b * a."""
    return _quaternion_matrix(r, -1)


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The quaternion product a * b, computed as Q(a) b."""
    return (Q(a) @ np.asarray(b, dtype=float)[..., None])[..., 0]


def rotation_matrix(r: np.ndarray) -> np.ndarray:
    """Eq. 17: R = (r4^2 - r^T r) I + 2 r r^T + 2 r4 K(r) for unit quaternions r of shape (..., 4)."""
    r = np.asarray(r, dtype=float)
    vector, scalar = r[..., :3], r[..., 3]
    squared_norm = np.einsum("...i,...i->...", vector, vector)
    return (
        (scalar**2 - squared_norm)[..., None, None] * np.eye(3)
        + 2 * vector[..., :, None] * vector[..., None, :]
        + 2 * scalar[..., None, None] * K(vector)
    )


def _require_unit_dual_quaternion(r: np.ndarray, s: np.ndarray) -> None:
    batch_shape = np.broadcast_shapes(r.shape[:-1], s.shape[:-1])
    if r.shape[-1] != 4 or s.shape[-1] != 4:
        raise InvalidInputError(f"r and s must have shape (..., 4); got {r.shape} and {s.shape}")
    if not (np.isfinite(r).all() and np.isfinite(s).all()):
        raise InvalidInputError("r and s must be finite")
    off_unit = np.abs(np.linalg.norm(r, axis=-1) - 1) > UNIT_TOLERANCE
    off_orthogonal = np.abs(np.einsum("...i,...i->...", r, s)) > UNIT_TOLERANCE * np.maximum(
        1, np.linalg.norm(s, axis=-1)
    )
    for bad, what in ((off_unit, "|r| = 1 (eq. 13)"), (off_orthogonal, "r^T s = 0 (eq. 14)")):
        bad = np.broadcast_to(bad, batch_shape)
        if bad.any():
            raise InvalidInputError(f"{batch_location(bad, batch_shape)}the dual quaternion violates {what}")


def to_transform(r: np.ndarray, s: np.ndarray, *, normalize: bool = False) -> np.ndarray:
    """The 4x4 homogeneous transform of the dual quaternion r + eps s (eqs. 17-20).

    R is eq. 17 (equivalently the top-left block of W(r)^T Q(r), eq. 18); the translation quaternion is
    W(r)^T s = (1/2) [t; 0] (eqs. 19-20), so t = 2 (W(r)^T s)[:3]. By default r and s must satisfy eqs. 13-14 to
    UNIT_TOLERANCE; `normalize=True` first maps a dual quaternion that is unit only to its printed precision to
    the nearest unit one (`normalized`).
    """
    r, s = np.asarray(r, dtype=float), np.asarray(s, dtype=float)
    if normalize:
        r, s = normalized(r, s)
    _require_unit_dual_quaternion(r, s)
    return unchecked_transform(r, s)


def normalized(r: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unit dual quaternion nearest r + eps s: r / |r|, and s / |r| without its component along r (eqs. 13-14).

    For dual quaternions that are unit only to the digits they were written with; a zero or non-finite r is an
    InvalidInputError, not a guess.
    """
    r, s = np.asarray(r, dtype=float), np.asarray(s, dtype=float)
    if r.shape[-1:] != (4,) or s.shape[-1:] != (4,):
        raise InvalidInputError(f"r and s must have shape (..., 4); got {r.shape} and {s.shape}")
    length = np.linalg.norm(r, axis=-1, keepdims=True)
    if not (np.isfinite(r).all() and np.isfinite(s).all()) or (length == 0).any():
        raise InvalidInputError("normalizing needs finite r and s with r non-zero")
    r, s = r / length, s / length
    return r, s - np.sum(r * s, axis=-1, keepdims=True) * r


def unchecked_transform(r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """`to_transform` for callers that guarantee eqs. 13-14 hold (the `dq` solver), without re-checking."""
    batch_shape = np.broadcast_shapes(r.shape[:-1], s.shape[:-1])
    T = np.zeros((*batch_shape, 4, 4))
    T[..., :3, :3] = rotation_matrix(r)
    T[..., :3, 3] = 2 * (np.swapaxes(W(r), -1, -2) @ s[..., None])[..., :3, 0]
    T[..., 3, 3] = 1
    return T


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion r (scalar last, r4 >= 0) of rotation matrices R (eqs. 21-24).

    Eqs. 21-22 divide by 4 r4, which loses accuracy as the rotation approaches 180 degrees; eqs. 23-24
    treat r4 = 0 exactly. Both are the same idea: read r from r r^T and r4 r, picking the largest of
    |r1|..|r4| as the pivot (Shepperd's rule), which covers eq. 21-22 (pivot r4) and, continuously, the
    180-degree case of eqs. 23-24 (pivot one of r1..r3, taken from a column of (R + I) / 2).
    """
    R = np.asarray(R, dtype=float)
    trace = np.trace(R, axis1=-2, axis2=-1)
    diagonal = np.diagonal(R, axis1=-2, axis2=-1)
    # 4 r_i^2 for i = 1..3 is 1 + 2 R_ii - trace; 4 r4^2 = 1 + trace (eq. 21).
    four_squares = np.concatenate([1 + 2 * diagonal - trace[..., None], (1 + trace)[..., None]], -1)
    pivot = np.argmax(four_squares, axis=-1)
    # Symmetric and antisymmetric parts give 4 r_i r_j (i != j) and 4 r4 r_i (eq. 22).
    sym = R + np.swapaxes(R, -1, -2)
    anti = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    products = np.empty((*R.shape[:-2], 4, 4))  # products[..., i, j] = 4 r_i r_j
    products[..., :3, :3] = sym
    products[..., :3, 3] = anti
    products[..., 3, :3] = anti
    idx = np.arange(4)
    products[..., idx, idx] = four_squares
    row = np.take_along_axis(products, pivot[..., None, None], axis=-2)[..., 0, :]
    pivot_value = np.take_along_axis(four_squares, pivot[..., None], axis=-1)
    r = row / (2 * np.sqrt(pivot_value))
    return np.where(r[..., 3:] < 0, -r, r)


def from_transform(T: np.ndarray, *, normalize: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The dual quaternion (r, s) of 4x4 homogeneous transforms T (eqs. 21-25), with r4 >= 0.

    r comes from R (eqs. 21-24, see `rotation_to_quaternion`); s = W(r) t with t = (1/2) [t; 0] (eq. 25).
    `normalize=True` replaces R by the nearest proper rotation first (for matrices printed to a few digits); a
    matrix whose nearest orthogonal matrix is a reflection is still refused.
    """
    T = np.asarray(T, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise InvalidInputError(f"T must have shape (..., 4, 4); got {T.shape}")
    if not np.isfinite(T).all():
        raise InvalidInputError("T must be finite")
    R = T[..., :3, :3]
    if normalize:
        U, _, Vt = np.linalg.svd(R)
        R = np.where((np.linalg.det(U @ Vt) > 0)[..., None, None], U @ Vt, R)
    orthonormality = np.linalg.norm(np.swapaxes(R, -1, -2) @ R - np.eye(3), axis=(-2, -1))
    improper = (orthonormality > 1e-6) | (np.linalg.det(R) < 0)
    bottom_row = np.abs(T[..., 3, :] - [0, 0, 0, 1]).max(axis=-1) > 0
    for bad, what in ((improper, "a proper rotation"), (bottom_row, "a bottom row of [0, 0, 0, 1]")):
        if bad.any():
            raise InvalidInputError(f"{batch_location(bad, T.shape[:-2])}T is not a rigid transform: it needs {what}")
    r = rotation_to_quaternion(R)
    translation = np.concatenate([T[..., :3, 3] / 2, np.zeros((*T.shape[:-2], 1))], -1)
    s = (W(r) @ translation[..., None])[..., 0]
    return r, s


def screw(r: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The screw (n, theta, d, p) of a dual quaternion (eqs. 11-12 and the appendix, eqs. 70-75).

    The motion is a translation d along the unit axis n and a rotation theta about the line with direction n
    through the point p. theta is in [0, pi] (r is taken with r4 >= 0). Eq. 70 as printed reads
    d = 2 s4 / sin(theta / 2), but eq. 12 gives s4 = -(d / 2) sin(theta / 2), so the sign is flipped here;
    d equals n . t, which the tests check. Of the line's points (eq. 74) p is the one perpendicular to n,
    the closest to the origin, solved from eq. 72 as p = n x (p x n). When sin(theta / 2) is below
    PURE_TRANSLATION_SIN the motion is a pure translation: theta = 0, n = t / |t| (n = [0, 0, 1] for the
    identity), d = |t| and p = 0.
    """
    r, s = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(s, dtype=float))
    _require_unit_dual_quaternion(r, s)
    flip = r[..., 3:] < 0
    r, s = np.where(flip, -r, r), np.where(flip, -s, s)
    sin_half = np.linalg.norm(r[..., :3], axis=-1)
    cos_half = r[..., 3]
    theta = 2 * np.arctan2(sin_half, cos_half)
    rotating = sin_half > PURE_TRANSLATION_SIN
    safe_sin = np.where(rotating, sin_half, 1.0)
    n_rot = r[..., :3] / safe_sin[..., None]
    d_rot = -2 * s[..., 3] / safe_sin
    p_cross_n = (s[..., :3] - (d_rot / 2 * cos_half)[..., None] * n_rot) / safe_sin[..., None]
    p_rot = np.cross(n_rot, p_cross_n)

    t = 2 * (np.swapaxes(W(r), -1, -2) @ s[..., None])[..., :3, 0]
    t_norm = np.linalg.norm(t, axis=-1)
    n_trans = np.where((t_norm > 0)[..., None], t / np.where(t_norm > 0, t_norm, 1)[..., None], [0.0, 0, 1])
    n = np.where(rotating[..., None], n_rot, n_trans)
    d = np.where(rotating, d_rot, t_norm)
    p = np.where(rotating[..., None], p_rot, 0.0)
    return n, np.where(rotating, theta, 0.0), d, p


def pure(v: np.ndarray) -> np.ndarray:
    """The quaternion [v; 0] of vectors of shape (..., 3): eq. 27 for directions, twice eq. 26 for points."""
    v = np.asarray(v, dtype=float)
    return np.concatenate([v, np.zeros((*v.shape[:-1], 1))], -1)


# Q([a; 0])^T W([b; 0]) is bilinear in (a, b): entry [i, j] is its value for a = e_i, b = e_j.
_PRODUCT_BASIS = np.einsum("iab,jac->ijbc", Q(pure(np.eye(3))), W(pure(np.eye(3))))


def product_sum(M: np.ndarray) -> np.ndarray:
    """sum_k w_k Q(a_k)^T W(b_k) for pure quaternions a_k = [a_k; 0], b_k = [b_k; 0].

    The sum is bilinear in (a_k, b_k), so it depends on the data only through M = sum_k w_k a_k b_k^T
    (shape (..., 3, 3)): one small matrix product instead of a 4x4 product per feature (eq. 35).
    """
    return np.tensordot(np.asarray(M, dtype=float), _PRODUCT_BASIS, axes=([-2, -1], [0, 1]))


# Horn's N (`horn-quaternion`) is linear in its cross-moment too; its basis lives beside the product basis, where the
# compiled kernel reads both.
def horn_matrix(S: np.ndarray) -> np.ndarray:
    """Horn's N (scalar first) from M's entries S_ab = sum x'_a y'_b (Sec. 4), for S of shape (..., 3, 3)."""
    Sxx, Sxy, Sxz = S[..., 0, 0], S[..., 0, 1], S[..., 0, 2]
    Syx, Syy, Syz = S[..., 1, 0], S[..., 1, 1], S[..., 1, 2]
    Szx, Szy, Szz = S[..., 2, 0], S[..., 2, 1], S[..., 2, 2]
    return np.stack(
        [
            np.stack([Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx], -1),
            np.stack([Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz], -1),
            np.stack([Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy], -1),
            np.stack([Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz], -1),
        ],
        -2,
    )


_N_BASIS = horn_matrix(np.eye(9).reshape(3, 3, 3, 3))  # N for S = e_a e_b^T, indexed [a, b]
