"""The information bound: the first-order covariance of the minimiser of the one cost (docs/design.md, Sec. 15).

E(R, t) = sum_j b_j |R p0_j + t - p_j|^2 + sum_i a_i |R n0_i - n_i|^2 (Sec. 3). At the true pose the residuals
vanish, so to first order in the noise the estimate moves by dx = -H^-1 g, with the Gauss-Newton information
H = sum_j b_j J_j^T J_j + sum_i a_i K_i^T K_i and the gradient g = sum_j b_j J_j^T e_j + sum_i a_i K_i^T f_i of the
measurement noise e (points) and f (directions). With the pose perturbed as R -> exp([delta]x) R, t -> t + dt,
the residual Jacobians are J_j = [-[R p0_j]x, I] and K_i = [-[R n0_i]x, 0] (R p0, not R p0 + t: t is added after
the rotation). Hence the sandwich

    cov(delta, dt) = H^-1 (sum_j b_j^2 J_j^T S_p J_j + sum_i a_i^2 K_i^T S_n K_i) H^-1,

S_p and S_n the per-coordinate noise variances; with weights equal to the inverse variances it is H^-1, the
Cramer-Rao bound for Gaussian noise. A unit direction measured as normalise(R n0 + noise) carries, to first order,
the noise projected onto the tangent plane (I - n n^T) noise; since (I - n n^T) [n]x = [n]x the projection drops
out of K^T S K, so the same formula holds. Everything needs only weighted moments of the rotated features, so a
million points cost three passes.
"""

import numpy as np

from . import dualquat
from .errors import DegenerateInputError, InvalidInputError, batch_location
from .problem import validate

INFORMATION_GAP = 1e-10
"""The rotation is unobservable (collinear points and no directions, for example) when the smallest eigenvalue of
its information, with the translation eliminated, is below this fraction of the largest."""

ANGLE_UNDEFINED = 1e-6
"""Radians: within this of 0 or pi the rotation angle is not differentiable in the rotation (|delta| at 0), so it
has no first-order standard deviation."""

_SKEW_BASIS = np.array([dualquat.K(e) for e in np.eye(3)])  # [e_k]x, so [v]x = sum_k v_k [e_k]x


def covariance(
    model_points,
    transform,
    *,
    model_directions=None,
    point_weights=None,
    direction_weights=None,
    point_sigma=1.0,
    direction_sigma=0.0,
) -> np.ndarray:
    """The (..., 6, 6) first-order covariance of the estimate: rotation vector delta (estimated R =
    exp([delta]x) R, in the measured frame), then translation error, for independent Gaussian noise of
    `point_sigma` (`direction_sigma`) on every measured coordinate; a (3,) sigma gives one per axis.

    Batched over the leading dimensions of points, directions, weights and transform. Raises InvalidInputError
    for bad input and DegenerateInputError where the features do not determine the pose (no positive point
    weight, or a rotation about some axis that nothing constrains).
    """
    problem = validate(
        model_points,
        model_points,
        model_directions=model_directions,
        measured_directions=model_directions,
        point_weights=point_weights,
        direction_weights=direction_weights,
        estimator="covariance",
    )
    T = _transform(transform)
    try:
        batch = np.broadcast_shapes(problem.batch_shape, T.shape[:-2])
    except ValueError:
        raise InvalidInputError(
            f"the leading (batch) dimensions do not broadcast: features {problem.batch_shape}, transform {T.shape}"
        ) from None
    if not np.isfinite(problem.model_points).all():
        bad = ~np.isfinite(np.broadcast_to(problem.model_points, (*batch, *problem.model_points.shape[-2:])))
        where = batch_location(bad.any(axis=(-2, -1)), batch)
        raise InvalidInputError(f"{where}model_points contain NaN or infinite values")
    point_variance = _variance(point_sigma, "point_sigma")
    direction_variance = _variance(direction_sigma, "direction_sigma")

    # The levers of the rotation are R p0, not R p0 + t: the perturbation rotates before t is added.
    R_transposed = np.swapaxes(T[..., :3, :3], -1, -2)
    rotated_points, rotated_directions = problem.model_points @ R_transposed, problem.model_directions @ R_transposed
    b, a = problem.point_weights, problem.direction_weights
    # Moments about the weighted centroid w, not the origin: raw second moments of a cloud far from the origin
    # cancel (eps (|w| / spread)^2 relative). With dt_c = dt - [w]x delta the information is block-diagonal;
    # x = A x_c, A = [[I, 0], [[w]x, I]], maps the covariance back exactly.
    total = b.sum(axis=-1)[..., None]
    centroid = np.einsum("...n,...ni->...i", b, rotated_points) / np.where(total > 0, total, 1.0)
    centred = rotated_points - centroid[..., None, :]
    information = _point_block(centred, b, np.ones(3)) + _direction_block(rotated_directions, a, np.ones(3))
    noise = _point_block(centred, b**2, point_variance) + _direction_block(rotated_directions, a**2, direction_variance)
    _require_observable(information, batch)
    inverse = np.linalg.inv(information)
    shift = np.broadcast_to(np.eye(6), (*batch, 6, 6)).copy()
    shift[..., 3:, :3] = dualquat.K(centroid)
    return shift @ inverse @ noise @ inverse @ np.swapaxes(shift, -1, -2)


def pose_standard_deviations(covariance: np.ndarray, transform) -> np.ndarray:
    """(..., 4): the standard deviations of the translation x, y, z and of the rotation angle theta (radians).

    theta of exp([delta]x) R moves by u . delta to first order, u the unit rotation axis of R (as u^T J_l^-1 =
    u^T for the left Jacobian of SO(3)); NaN where theta is within ANGLE_UNDEFINED of 0 or pi."""
    cov = np.asarray(covariance, dtype=float)
    if cov.shape[-2:] != (6, 6):
        raise InvalidInputError(f"covariance must have shape (..., 6, 6); got {cov.shape}")
    T = _transform(transform)
    r = dualquat.rotation_to_quaternion(T[..., :3, :3])
    sine = np.linalg.norm(r[..., :3], axis=-1, keepdims=True)
    theta = 2 * np.arctan2(sine[..., 0], np.abs(r[..., 3]))
    axis = r[..., :3] / np.where(sine > 0, sine, 1.0)
    angle_variance = np.einsum("...i,...ij,...j->...", axis, cov[..., :3, :3], axis)
    defined = (theta > ANGLE_UNDEFINED) & (theta < np.pi - ANGLE_UNDEFINED)
    translation = np.sqrt(np.diagonal(cov[..., 3:, 3:], axis1=-2, axis2=-1))
    angle = np.where(defined, np.sqrt(np.maximum(angle_variance, 0.0)), np.nan)
    return np.concatenate([translation, angle[..., None]], axis=-1)


def _transform(transform) -> np.ndarray:
    T = np.asarray(transform, dtype=float)
    if T.shape[-2:] != (4, 4):
        raise InvalidInputError(f"transform must have shape (..., 4, 4); got {T.shape}")
    if not np.isfinite(T).all():
        raise InvalidInputError("transform contains NaN or infinite values")
    R = T[..., :3, :3]
    off = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-2, -1))
    if (off > 1e-6).any() or (np.linalg.det(R) < 0).any():
        raise InvalidInputError("transform's upper-left 3x3 must be a rotation (orthonormal, det +1) within 1e-6")
    return T


def _variance(sigma, name: str) -> np.ndarray:
    s = np.asarray(sigma, dtype=float)
    if s.shape not in ((), (3,)):
        raise InvalidInputError(f"{name} must be a number or one per axis, shape (3,); got shape {s.shape}")
    if not np.isfinite(s).all() or (s < 0).any():
        raise InvalidInputError(f"{name} must be finite and non-negative; got {sigma!r}")
    return np.broadcast_to(s**2, (3,))


def _rotation_block(second_moment: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """sum_j c_j [v_j]x^T S [v_j]x from the weighted second moment sum_j c_j v_j v_j^T, S = diag(variance)."""
    basis = np.einsum("pmj,m,qmk->pqjk", _SKEW_BASIS, variance, _SKEW_BASIS)
    return np.einsum("...pq,pqjk->...jk", second_moment, basis)


def _point_block(rotated: np.ndarray, c: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """sum_j c_j J_j^T S J_j for J_j = [-[v_j]x, I]: [[sum c [v]x^T S [v]x, [m1]x S], [-S [m1]x, m0 S]]."""
    m0 = c.sum(axis=-1)
    weighted = c[..., None] * rotated
    m1 = weighted.sum(axis=-2)
    m2 = np.swapaxes(weighted, -1, -2) @ rotated
    S = np.diag(variance)
    cross = dualquat.K(m1) @ S
    block = np.zeros((*m1.shape[:-1], 6, 6))  # m1's shape: a model shared by a batch of transforms broadcasts
    block[..., :3, :3] = _rotation_block(m2, variance)
    block[..., :3, 3:] = cross
    block[..., 3:, :3] = np.swapaxes(cross, -1, -2)
    block[..., 3:, 3:] = m0[..., None, None] * S
    return block


def _direction_block(rotated: np.ndarray, c: np.ndarray, variance: np.ndarray) -> np.ndarray:
    block = np.zeros((*rotated.shape[:-2], 6, 6))
    if rotated.shape[-2]:
        block[..., :3, :3] = _rotation_block(np.swapaxes(c[..., None] * rotated, -1, -2) @ rotated, variance)
    return block


def _require_observable(information: np.ndarray, batch: tuple[int, ...]) -> None:
    translation = information[..., 3, 3]  # the sum of the point weights, the same on the three axes
    no_points = ~(translation > 0)
    if no_points.any():
        raise DegenerateInputError(
            f"{batch_location(no_points, batch)}no point has a positive weight, so nothing fixes the translation"
        )
    # The rotation's information with the translation eliminated (a Schur complement): the inertia about the
    # weighted centroid plus the directions' share, independent of where the origin lies.
    coupling = information[..., :3, 3:]
    reduced = information[..., :3, :3] - coupling @ np.swapaxes(coupling, -1, -2) / translation[..., None, None]
    eigenvalues = np.linalg.eigvalsh(reduced)
    flat = ~(eigenvalues[..., 0] > INFORMATION_GAP * eigenvalues[..., -1])
    if flat.any():
        raise DegenerateInputError(
            f"{batch_location(flat, batch)}the features leave a rotation unconstrained (points on one line and no "
            "direction off it), so the pose has no finite covariance"
        )
