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
out of K^T S K, so the same formula holds.

About the weighted centroid c0 of the model points (dt_c = dt - [R c0]x delta) H is block-diagonal,
diag(H_r, W I) with W = sum b, so with v_j = R (p0_j - c0)

    cov_rr = H_r^-1 N_rr H_r^-1,   cov_rt = H_r^-1 [sum b^2 v]x S_p / W,   cov_tt = sum b^2 S_p / W^2,

N_rr = sum b^2 [v]x^T S_p [v]x + sum a^2 [n]x^T S_n [n]x; x = A x_c, A = [[I, 0], [[R c0]x, I]], maps it back to
the given origin exactly. Each of these sums is carried as a mantissa of order one times a power of two: the
coordinates about the moments' reference point (Sec. 8), the weights and the sigmas each divided by the power of
two just above their extent or largest value, each sum by the power of two just above its largest entry.
Scaling by powers of two is exact, so scaling the coordinates, weights or noise by one changes only exponents,
any other scale computes as at unit scale, and a weight of 1e200 beside weights of 1, whose square and whose
lever's square leave double precision, is carried by the exponents. Nothing overflows or underflows except a
term negligible beside another, and a covariance outside double precision's range is refused, not returned as
infinity or zero.
"""

import numpy as np

from . import dualquat
from .errors import DegenerateInputError, InvalidInputError, batch_location
from .estimator import ROTATION_TOLERANCE
from .problem import validate

INFORMATION_GAP = 1e-10
"""The rotation is unobservable (collinear points and no directions, for example) when the smallest eigenvalue of
its information, with the translation eliminated, is below this fraction of the largest."""

ANGLE_UNDEFINED = 1e-6
"""Radians: within this of 0 or pi the rotation angle is not differentiable in the rotation (|delta| at 0), so it
has no first-order standard deviation."""

_SKEW_BASIS = np.array([dualquat.K(e) for e in np.eye(3)])  # [e_k]x, so [v]x = sum_k v_k [e_k]x

_ZERO = -(2**24)
"""The exponent of a zero term: far below any exponent of a number (|e| < 1100) and of their products, so that
aligning another term to it, or it to another, gives exactly zero."""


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
    `point_sigma` (`direction_sigma`) on every measured coordinate; a (3,) sigma gives one per axis. The weights
    weight the cost: when they are the inverse noise variances this is the Cramer-Rao bound H^-1, otherwise the
    sandwich, so scaling all weights by one factor leaves it unchanged.

    Batched over the leading dimensions of points, directions, weights and transform. Raises InvalidInputError
    for bad input (the transform must be rigid: bottom row (0, 0, 0, 1), a rotation block orthonormal to
    ROTATION_TOLERANCE with det +1) and for a covariance outside double precision's range, and
    DegenerateInputError where the features do not determine the pose (no point, or a rotation about some axis
    that nothing constrains).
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
    point_variance, point_variance_exponent = _variance(point_sigma, "point_sigma")
    direction_variance, direction_variance_exponent = _variance(direction_sigma, "direction_sigma")
    if problem.model_points.shape[-2] == 0:
        raise DegenerateInputError(
            f"{batch_location(np.ones(batch, bool), batch)}no point has a positive weight, so nothing fixes the "
            "translation"
        )
    R = T[..., :3, :3]
    points, directions = _PointSums(problem), _DirectionSums(problem)

    def rotated(second_moment):  # R M R^T: the levers R v of the measured frame
        return R @ second_moment @ np.swapaxes(R, -1, -2)

    information, information_exponent = _add(
        _term(_rotation_block(rotated(points.spread), np.ones(3)), points.weight + 2 * points.scale, batch),
        _term(_rotation_block(rotated(directions.spread), np.ones(3)), directions.weight, batch),
    )
    _require_observable(information, batch)
    noise, noise_exponent = _add(
        _term(
            _rotation_block(rotated(points.noise_spread), point_variance),
            2 * (points.weight + points.scale + points.noise) + point_variance_exponent,
            batch,
        ),
        _term(
            _rotation_block(rotated(directions.noise_spread), direction_variance),
            2 * directions.weight + direction_variance_exponent,
            batch,
        ),
    )
    inverse = np.linalg.inv(information)
    # About the centroid, in units of 2^exponent each: cov_rr = H_r^-1 N_rr H_r^-1 with H_r = 2^e_h information;
    # cov_rt = H_r^-1 [sum b^2 v]x S_p / W, sum b^2 v = 2^(2 e_b + e_L + e_U) R lever, W = 2^e_b total;
    # cov_tt = S_p sum b^2 / W^2.
    rr = _term(_symmetric(inverse @ noise @ inverse), noise_exponent - 2 * information_exponent, batch)
    lever = (R @ points.noise_lever[..., None])[..., 0]
    rt = _term(
        inverse @ dualquat.K(lever) * point_variance / points.total[..., None, None],
        points.weight + points.scale + points.noise + point_variance_exponent - information_exponent,
        batch,
    )
    tt = _term(
        np.eye(3) * point_variance * (points.squared_total / points.total**2)[..., None, None],
        point_variance_exponent,
        batch,
    )
    # The translation at the given origin: dt = dt_c + [w]x delta, w = R c0.
    centre = points.origin + np.ldexp(points.centroid, points.scale[..., None])
    shift, shift_exponent = _split((R @ centre[..., None])[..., 0])
    shift = dualquat.K(shift)
    tr = _add((shift @ rr[0], rr[1] + shift_exponent), (np.swapaxes(rt[0], -1, -2), rt[1]))
    cross = shift @ rt[0]
    tt = _add(
        (_symmetric(shift @ rr[0] @ np.swapaxes(shift, -1, -2)), rr[1] + 2 * shift_exponent),
        (cross + np.swapaxes(cross, -1, -2), rt[1] + shift_exponent),
        tt,
    )
    out = np.empty((*batch, 6, 6))
    with np.errstate(over="ignore", under="ignore"):  # a result outside the range is refused below
        out[..., :3, :3] = _value(*rr)
        out[..., 3:, :3] = _value(*tr)
        out[..., 3:, 3:] = _value(*tt)
    out[..., :3, 3:] = np.swapaxes(out[..., 3:, :3], -1, -2)
    _require_representable(out, (rr, tt), batch)
    return out


def pose_standard_deviations(covariance: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """(..., 4): the standard deviations of the translation x, y, z and of the rotation angle theta (radians).

    theta of exp([delta]x) R moves by u . delta to first order, u the unit rotation axis of R (as u^T J_l^-1 =
    u^T for the left Jacobian of SO(3)); NaN where theta is within ANGLE_UNDEFINED of 0 or pi. The leading
    (batch) dimensions of the covariance and the transform broadcast. InvalidInputError for a covariance that is
    not real, finite and of shape (..., 6, 6) with a non-negative diagonal, or a transform that is not rigid."""
    cov = _real(covariance, "covariance")
    if cov.ndim < 2 or cov.shape[-2:] != (6, 6):
        raise InvalidInputError(f"covariance must have shape (..., 6, 6); got {cov.shape}")
    finite = np.isfinite(cov).all(axis=(-2, -1))
    if not finite.all():
        raise InvalidInputError(f"{batch_location(~finite, cov.shape[:-2])}covariance contains NaN or infinite values")
    negative = (np.diagonal(cov, axis1=-2, axis2=-1) < 0).any(axis=-1)
    if negative.any():
        raise InvalidInputError(
            f"{batch_location(negative, cov.shape[:-2])}covariance has a negative variance on its diagonal"
        )
    T = _transform(transform)
    try:
        batch = np.broadcast_shapes(cov.shape[:-2], T.shape[:-2])
    except ValueError:
        raise InvalidInputError(
            f"the leading (batch) dimensions do not broadcast: covariance {cov.shape}, transform {T.shape}"
        ) from None
    r = dualquat.rotation_to_quaternion(T[..., :3, :3])
    sine = np.linalg.norm(r[..., :3], axis=-1, keepdims=True)
    theta = 2 * np.arctan2(sine[..., 0], np.abs(r[..., 3]))
    axis = r[..., :3] / np.where(sine > 0, sine, 1.0)
    angle_variance = np.einsum("...i,...ij,...j->...", axis, cov[..., :3, :3], axis)
    defined = (theta > ANGLE_UNDEFINED) & (theta < np.pi - ANGLE_UNDEFINED)
    translation = np.sqrt(np.diagonal(cov[..., 3:, 3:], axis1=-2, axis2=-1))
    angle = np.where(defined, np.sqrt(np.maximum(angle_variance, 0.0)), np.nan)
    return np.concatenate([np.broadcast_to(translation, (*batch, 3)), np.broadcast_to(angle, batch)[..., None]], -1)


class _PointSums:
    """The point sums of `covariance` for a batch of problems, each a mantissa with the power of two it is in.

    x = (p0 - o) / 2^scale about the moments' reference point o (docs/design.md, Sec. 8), |x| < 1, and b' =
    b / 2^weight in (0, 1), both exact; y = x - centroid about the b'-weighted centroid, u = b' y = 2^noise un with
    the largest |un| in [0.5, 1). The sums in b'^2 are taken of un: b'^2 |y|^2 itself underflows where one weight
    dwarfs the others (its lever about the centroid is as small as their share), though the covariance does not.
    """

    def __init__(self, problem) -> None:
        moments = problem.moments  # InvalidInputError for coordinates that are not finite or whose differences overflow
        b = problem.point_weights
        self.weight = _exponent(b.max(axis=-1))
        self.scale = _exponent(moments.scale)
        weights = np.ldexp(b, -self.weight[..., None])
        with np.errstate(over="ignore", invalid="ignore"):  # a weightless point far off: dropped next
            x = np.ldexp(problem.model_points - moments.model_origin[..., None, :], -self.scale[..., None, None])
        x = np.where(weights[..., None] > 0, x, 0.0)
        self.origin = moments.model_origin
        self.total = weights.sum(axis=-1)
        self.squared_total = np.einsum("...n,...n->...", weights, weights)
        self.centroid = np.einsum("...n,...ni->...i", weights, x) / self.total[..., None]
        y = x - self.centroid[..., None, :]
        u = weights[..., None] * y
        self.spread = np.swapaxes(u, -1, -2) @ y  # sum b' y y^T
        self.noise = _exponent(np.abs(u).max(axis=(-2, -1)))
        un = np.ldexp(u, -self.noise[..., None, None])
        self.noise_spread = np.swapaxes(un, -1, -2) @ un  # sum b'^2 y y^T / 2^(2 noise)
        self.noise_lever = np.einsum("...n,...ni->...i", weights, un)  # sum b'^2 y / 2^noise


class _DirectionSums:
    """sum a' n0 n0^T and sum a'^2 n0 n0^T with a' = a / 2^weight in [0, 1) (exact), unit n0: no scale needed."""

    def __init__(self, problem) -> None:
        a = problem.direction_weights
        self.weight = _exponent(a.max(axis=-1, initial=0.0))
        weights = np.ldexp(a, -self.weight[..., None])
        weighted = weights[..., None] * problem.model_directions
        self.spread = np.swapaxes(weighted, -1, -2) @ problem.model_directions
        self.noise_spread = np.swapaxes(weights[..., None] * weighted, -1, -2) @ problem.model_directions


def _exponent(x: np.ndarray) -> np.ndarray:
    """e with x / 2^e in [0.5, 1) (0 for x = 0): dividing by 2^e is exact."""
    return np.frexp(x)[1].astype(np.int64)


def _split(x: np.ndarray, axes: tuple[int, ...] = (-1,)) -> tuple[np.ndarray, np.ndarray]:
    """(mantissa, exponent) with x = mantissa 2^exponent, the largest |mantissa| over `axes` in [0.5, 1); _ZERO
    where x is zero."""
    largest = np.abs(x).max(axis=axes)
    exponent = np.where(largest > 0, _exponent(largest), _ZERO)
    return np.ldexp(x, np.expand_dims(np.where(largest > 0, -exponent, 0), axes)), exponent


def _term(matrix: np.ndarray, exponent: np.ndarray, batch: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """matrix 2^exponent as a normalised (mantissa, exponent) of the batch's shape."""
    mantissa, own = _split(np.broadcast_to(matrix, (*batch, *matrix.shape[-2:])), (-2, -1))
    return mantissa, np.where(own > _ZERO, own + exponent, _ZERO)


def _add(*terms: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The sum of (mantissa, exponent) terms, aligned to the largest exponent: a term more than 2^1074 below it
    becomes exactly zero, which leaves the sum's rounding unchanged."""
    exponent = np.maximum.reduce([e for _, e in terms])
    return sum(np.ldexp(m, (e - exponent)[..., None, None]) for m, e in terms), exponent


def _value(mantissa: np.ndarray, exponent: np.ndarray) -> np.ndarray:
    return np.ldexp(mantissa, exponent[..., None, None])


def _symmetric(matrix: np.ndarray) -> np.ndarray:
    return (matrix + np.swapaxes(matrix, -1, -2)) / 2


def _require_representable(out: np.ndarray, blocks, batch: tuple[int, ...]) -> None:
    """InvalidInputError where a variance lies beyond double precision's largest number or below its smallest
    normal one (where it would keep fewer digits, or none): the units of the input leave no room for the answer."""
    with np.errstate(divide="ignore"):  # zero variances (no noise) have no magnitude to check
        log10 = np.concatenate(
            [np.log10(np.abs(np.diagonal(m, axis1=-2, axis2=-1))) + e[..., None] * np.log10(2) for m, e in blocks],
            axis=-1,
        )
    finite = np.isfinite(out).all(axis=(-2, -1))
    tiny = (log10 < np.log10(np.finfo(float).tiny)) & (log10 > -np.inf)
    bad = ~finite | tiny.any(axis=-1)
    if bad.any():
        first = log10[tuple(np.argwhere(bad)[0])] if batch else log10
        present = first[first > -np.inf]
        raise InvalidInputError(
            f"{batch_location(bad, batch)}the covariance lies outside double precision's range: its variances "
            f"span about 1e{round(present.min())} to 1e{round(present.max())}, normal doubles "
            f"{np.finfo(float).tiny:.2g} to {np.finfo(float).max:.2g}; give the coordinates and sigmas in other units"
        )


def _transform(transform) -> np.ndarray:
    """The transform as float64, InvalidInputError unless it is rigid: T = [[R, t], [0 0 0 1]] (Sec. 2), finite,
    R^T R within ROTATION_TOLERANCE of I and det R > 0, the first bad one named in a batch."""
    T = _real(transform, "transform")
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise InvalidInputError(f"transform must have shape (..., 4, 4); got {T.shape}")
    batch = T.shape[:-2]
    finite = np.isfinite(T).all(axis=(-2, -1))
    if not finite.all():
        raise InvalidInputError(f"{batch_location(~finite, batch)}transform contains NaN or infinite values")
    bottom = np.array([0.0, 0.0, 0.0, 1.0])
    not_rigid = (T[..., 3, :] != bottom).any(axis=-1)
    if not_rigid.any():
        first = T[tuple(np.argwhere(not_rigid)[0])] if batch else T
        hint = (
            " (it looks transposed: the translation belongs in the last column)"
            if (first[:, 3] == bottom).all()
            else ""
        )
        raise InvalidInputError(
            f"{batch_location(not_rigid, batch)}transform's bottom row must be (0, 0, 0, 1); got "
            f"{tuple(float(v) for v in first[3])}{hint}"
        )
    R = T[..., :3, :3]
    off = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1))
    not_rotation = (off > ROTATION_TOLERANCE) | (np.linalg.det(R) < 0)
    if not_rotation.any():
        raise InvalidInputError(
            f"{batch_location(not_rotation, batch)}transform's upper-left 3x3 must be a rotation (orthonormal, "
            f"det +1) within {ROTATION_TOLERANCE:g}"
        )
    return T


def _real(value, name: str) -> np.ndarray:
    """The value as a float64 array; InvalidInputError for masked entries, ragged nesting or non-real dtypes."""
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        raise InvalidInputError(f"{name} must not have masked entries")
    try:
        array = np.asarray(np.ma.getdata(value))
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"{name} could not be read as an array: {error}") from None
    if array.dtype.kind not in "biuf":
        raise InvalidInputError(f"{name} must hold real numbers; got dtype {array.dtype}")
    return array.astype(float)


def _variance(sigma, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(mantissa (3,), exponent) of the per-axis noise variance sigma^2 = mantissa 2^exponent."""
    s = _real(sigma, name)
    if s.shape not in ((), (3,)):
        raise InvalidInputError(f"{name} must be a number or one per axis, shape (3,); got shape {s.shape}")
    if not np.isfinite(s).all() or (s < 0).any():
        raise InvalidInputError(f"{name} must be finite and non-negative; got {sigma!r}")
    exponent = _exponent(s.max())
    return np.broadcast_to(np.ldexp(s, -exponent) ** 2, (3,)), 2 * exponent


def _rotation_block(second_moment: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """sum_j c_j [v_j]x^T S [v_j]x from the weighted second moment sum_j c_j v_j v_j^T, S = diag(variance)."""
    basis = np.einsum("pmj,m,qmk->pqjk", _SKEW_BASIS, variance, _SKEW_BASIS)
    return np.einsum("...pq,pqjk->...jk", second_moment, basis)


def _require_observable(information: np.ndarray, batch: tuple[int, ...]) -> None:
    """The rotation's information about the centroid (the translation eliminated: the inertia about the weighted
    centroid plus the directions' share), a mantissa: its eigenvalues' ratio does not depend on the exponent."""
    eigenvalues = np.linalg.eigvalsh(information)
    flat = ~(eigenvalues[..., 0] > INFORMATION_GAP * eigenvalues[..., -1])
    if flat.any():
        raise DegenerateInputError(
            f"{batch_location(flat, batch)}the features leave a rotation unconstrained (points on one line, or weights "
            "that concentrate on points of one line, and no direction off it), so the pose has no finite covariance"
        )
