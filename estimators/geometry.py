"""Shared geometry: homogeneous transforms, the one cost E and the error metrics (docs/design.md, Secs. 2, 3, 6)."""

import numpy as np

from .dualquat import K, rotation_matrix


def homogeneous(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Stack rotations (..., 3, 3) and translations (..., 3) into 4x4 transforms."""
    R, t = np.asarray(R, dtype=float), np.asarray(t, dtype=float)
    T = np.zeros((*np.broadcast_shapes(R.shape[:-2], t.shape[:-1]), 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1
    return T


def from_reference_frames(
    T: np.ndarray, model_origin: np.ndarray, measured_origin: np.ndarray, scale: np.ndarray | float = 1.0
) -> np.ndarray:
    """Undo a change of frames: T maps (p0 - o0) / L to (p - o) / L; the result maps p0 to p."""
    out = np.array(T, dtype=float)
    shift = np.asarray(scale, dtype=float)[..., None] * T[..., :3, 3]
    out[..., :3, 3] = shift + measured_origin - (T[..., :3, :3] @ model_origin[..., None])[..., 0]
    return out


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """R p + t for points (..., N, 3)."""
    return points @ np.swapaxes(T[..., :3, :3], -1, -2) + T[..., None, :3, 3]


def cost(
    T: np.ndarray,
    model_points: np.ndarray,
    measured_points: np.ndarray,
    *,
    model_directions: np.ndarray | None = None,
    measured_directions: np.ndarray | None = None,
    point_weights: np.ndarray | None = None,
    direction_weights: np.ndarray | None = None,
) -> np.ndarray:
    """The one cost E(R, t) = sum a |R n0 - n|^2 + sum b |R p0 + t - p|^2 (docs/design.md, Sec. 3), shape (...)."""
    residual = apply(T, np.asarray(model_points, dtype=float)) - measured_points
    b = 1.0 if point_weights is None else np.asarray(point_weights, dtype=float)
    total = np.sum(b * np.sum(residual**2, axis=-1), axis=-1)
    if model_directions is not None:
        rotated = np.asarray(model_directions, dtype=float) @ np.swapaxes(T[..., :3, :3], -1, -2)
        a = 1.0 if direction_weights is None else np.asarray(direction_weights, dtype=float)
        total = total + np.sum(a * np.sum((rotated - measured_directions) ** 2, axis=-1), axis=-1)
    return total


def rotation_error(R_est: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """Angle of R_est R_true^T in radians, as 2 asin(|R_est - R_true|_F / (2 sqrt 2)): accurate near zero."""
    frobenius = np.linalg.norm(np.asarray(R_est) - R_true, axis=(-2, -1))
    return 2 * np.arcsin(np.minimum(frobenius / (2 * np.sqrt(2)), 1.0))


def translation_error(t_est: np.ndarray, t_true: np.ndarray) -> np.ndarray:
    """|t_est - t_true| in the data's units."""
    return np.linalg.norm(np.asarray(t_est) - t_true, axis=-1)


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of `angle` radians about `axis` (Rodrigues; the paper's eq. 62)."""
    n = np.asarray(axis, dtype=float)
    n = n / np.linalg.norm(n)
    return np.cos(angle) * np.eye(3) + (1 - np.cos(angle)) * np.outer(n, n) + np.sin(angle) * K(n)


def random_rotations(rng: np.random.Generator, shape: tuple[int, ...] = ()) -> np.ndarray:
    """Rotations uniformly distributed on SO(3) (normalised Gaussian quaternions)."""
    q = rng.standard_normal((*shape, 4))
    return rotation_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def rotation_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> np.ndarray:
    """`rotation_error` in degrees."""
    return np.degrees(rotation_error(R_est, R_true))


def pose_errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotation error in degrees, translation error in the data's units) of transforms (..., 4, 4)."""
    T_est, T_true = np.asarray(T_est, dtype=float), np.asarray(T_true, dtype=float)
    return rotation_error_deg(T_est[..., :3, :3], T_true[..., :3, :3]), translation_error(
        T_est[..., :3, 3], T_true[..., :3, 3]
    )


def nearest_rigid(T: np.ndarray) -> np.ndarray:
    """T with its rotation block replaced by the nearest rotation (SVD): stored ground truths are orthonormal only to
    the precision they were written with (7e-5 for the 3DMatch demo's gt.npy), and kiss-icp's Sophus aborts the
    process on a rotation that far from orthogonal."""
    U, _, Vt = np.linalg.svd(T[:3, :3])
    return homogeneous(U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt, T[:3, 3])
