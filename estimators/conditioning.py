"""Whether the features determine one rigid transform, and how precisely: the check every estimate passes first.

The rotation of the joint cost maximises tr(R^T H) over proper rotations, H the cross-covariance of model and
measured features (`Moments.cross_covariance`). With its singular values s1 >= s2 >= s3 and d the sign of det H,
the maximiser is unique exactly when the gap s2 + d s3 is positive (Umeyama 1991: rank at least two, and when
det H < 0, where the best proper rotation is a reflection's neighbour, also s2 > s3), and a perturbation dH of H
moves it by at most |dH| / gap. H as computed carries rounding of up to about (k + 8) eps times
`Moments.cross_magnitude`, with k the summation depth of its sums (`summation_depth`: n for n features up to
`moments.CHUNK`, since gamma_n bounds a sum of n terms in any order, Higham 2002, eq. 3.5; beyond, a chunk's n plus
one per further chunk) and a few eps for the centring and the SVD. Hence, per problem:

- gap at most that rounding: no unique optimum, whatever the estimator; DegenerateInputError naming the case;
- rounding / gap above MAX_IMPRECISION: the data fix the rotation only to that many radians; DegenerateInputError,
  or with on_degenerate="warn" the estimate with an IllConditionedWarning stating the precision.

That bound treats every entry of H as carrying the rounding of its largest one. Where it calls a problem
ill-conditioned, `require_determined` takes the closer look (`refined`): each entry's rounding bounded from the
per-axis sums of squares (Cauchy-Schwarz), and projected on the singular vectors of each of the three planes of
rotation, whose first-order move is (u_i^T dH v_j - u_j^T dH v_i) / (sigma_i + sigma_j) (the polar factor's
perturbation); only the plane of the two smaller singular values has the small denominator. So a long thin beam
or a line 1e-4 thick, whose small singular values come from small coordinates summed with small rounding, is
accepted, while the solve's own rounding (8 eps |H|, in every plane) still refuses data that are truly too thin.

Every threshold is relative to the problem's own scale (the moments are scale-free) and to its own rounding.
"""

import contextlib
import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np

from .errors import DegenerateInputError, IllConditionedWarning, batch_location
from .moments import CHUNK, Moments

EPS = float(np.finfo(float).eps)

MAX_IMPRECISION = 1e-6
"""Radians: a problem whose rotation the data fix only worse than this (rounding / gap) is ill-conditioned."""

OnDegenerate = Literal["raise", "warn"]


SOLVE_ROUNDING = 8
"""eps times |H| for the centring and the solve itself (SVD or eigenvector), beyond the rounding of the sums."""


def summation_depth(count):
    """The longest chain of roundings a sum of `count` terms puts on one term: `count` up to moments.CHUNK terms,
    whatever order they are added in; beyond, one chunk's chain plus one addition per further chunk, since every
    path adds CHUNK-term partial sums in order (plain arithmetic, so the compiled gate compiles this very code)."""
    return count if count <= CHUNK else CHUNK + (count - 1) // CHUNK


def rounding_of_sums(features: int, magnitude: np.ndarray) -> np.ndarray:
    """Absolute rounding of a sum of `features` terms whose absolute values add up to `magnitude`, plus the solve's."""
    return (summation_depth(features) + SOLVE_ROUNDING) * EPS * magnitude


def singular_values(H: np.ndarray) -> np.ndarray:
    """Descending singular values of (..., 3, 3) matrices; zero where LAPACK does not converge (no unique answer)."""
    try:
        return np.linalg.svd(H, compute_uv=False)
    except np.linalg.LinAlgError:
        flat = H.reshape(-1, 3, 3)
        values = np.zeros((len(flat), 3))
        for i, matrix in enumerate(flat):
            with contextlib.suppress(np.linalg.LinAlgError):
                values[i] = np.linalg.svd(matrix, compute_uv=False)
        return values.reshape((*H.shape[:-2], 3))


def determinant(H: np.ndarray) -> np.ndarray:
    """det of (..., 3, 3) matrices by cofactors along the first row, without LAPACK."""
    h = H
    return (
        h[..., 0, 0] * (h[..., 1, 1] * h[..., 2, 2] - h[..., 1, 2] * h[..., 2, 1])
        - h[..., 0, 1] * (h[..., 1, 0] * h[..., 2, 2] - h[..., 1, 2] * h[..., 2, 0])
        + h[..., 0, 2] * (h[..., 1, 0] * h[..., 2, 1] - h[..., 1, 1] * h[..., 2, 0])
    )


def _sum_of_squared_minors(H: np.ndarray) -> np.ndarray:
    """The sum of the squares of H's nine 2x2 minors: s1^2 s2^2 + s1^2 s3^2 + s2^2 s3^2 (Cauchy-Binet)."""
    h = [[H[..., i, j] for j in range(3)] for i in range(3)]
    total = 0.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for k, m in ((0, 1), (0, 2), (1, 2)):
            total = total + (h[i][k] * h[j][m] - h[i][m] * h[j][k]) ** 2
    return total


@dataclass(frozen=True)
class Conditioning:
    """How well each problem's features fix its rotation."""

    singular_values: np.ndarray  # s1 >= s2 >= s3 of H, (..., 3); NaN where the bound below settled it
    determinant_sign: np.ndarray  # d, (...)
    rounding: np.ndarray  # the absolute rounding H can carry, (...)
    gap: np.ndarray  # s2 + d s3, or a lower bound on it where that bound already shows it well conditioned
    refined_precision: np.ndarray | None = None  # the plane-by-plane bound (`refined`), inf where not taken

    @cached_property
    def undetermined(self) -> np.ndarray:
        """No unique optimum: the gap is within the rounding of H."""
        return self.gap <= self.rounding

    @cached_property
    def precision(self) -> np.ndarray:
        """How far rounding can move the rotation (radians, at most); infinite where it is undetermined."""
        with np.errstate(divide="ignore"):
            coarse = np.where(self.undetermined, np.inf, self.rounding / np.where(self.undetermined, 1.0, self.gap))
        return coarse if self.refined_precision is None else np.minimum(coarse, self.refined_precision)

    @cached_property
    def ill_conditioned(self) -> np.ndarray:
        return ~self.undetermined & (self.precision > MAX_IMPRECISION)


def assess_matrix(H: np.ndarray, features: int, magnitude: np.ndarray) -> Conditioning:
    """The conditioning of maximising tr(R^T H) for a cross-moment H summed from `features` terms whose absolute
    values add up to at most `magnitude` per entry.

    Most problems are settled without an SVD: with det H > 0 the gap s2 + s3 is at least s2, and the sum of squared
    minors e2 <= 3 s1^2 s2^2 gives s2 >= sqrt(e2 / 3) / |H|_F (less e2's own rounding, 16 eps |H|_F^4); where that
    bound already puts the precision within half of MAX_IMPRECISION, the SVD is skipped.
    """
    rounding = rounding_of_sums(features, magnitude)
    det = determinant(H)
    frobenius2 = np.einsum("...ij,...ij->...", H, H)
    with np.errstate(invalid="ignore", divide="ignore"):
        e2 = np.maximum(_sum_of_squared_minors(H) - 16 * EPS * frobenius2**2, 0.0)
        bound = np.sqrt(e2 / 3) / np.sqrt(frobenius2)
    clear = (det > 0) & (2 * rounding <= MAX_IMPRECISION * np.nan_to_num(bound))
    values = np.full((*H.shape[:-2], 3), np.nan)
    if not clear.all():
        values[~clear] = singular_values(H[~clear]) if clear.ndim else singular_values(H)
    sign = np.where(det < 0, -1.0, 1.0)
    gap = np.where(clear, bound, values[..., 1] + sign * values[..., 2])
    return Conditioning(singular_values=values, determinant_sign=sign, rounding=rounding, gap=gap)


def assess(moments: Moments) -> Conditioning:
    return assess_matrix(moments.cross_covariance, moments.features, moments.cross_magnitude)


def assess_problem(problem) -> Conditioning:
    """The conditioning of a validated `Problem`, with the plane-by-plane bound where the first finds it wanting."""
    m = problem.moments
    rounding = functools.partial(entry_rounding, problem, m)
    return refined(assess(m), m.cross_covariance, rounding, m.cross_magnitude)


def refined(conditioning: Conditioning, H: np.ndarray, entry_rounding, magnitude: np.ndarray) -> Conditioning:
    """`conditioning` with the plane-by-plane bound (module notes) for its ill-conditioned problems.

    `entry_rounding(flagged)` gives the (k, 3, 3) bounds on the rounding of each entry of H for the k flagged
    problems; `magnitude` is the scale of H's solve rounding (`Moments.cross_magnitude`, or the feature subset's).
    """
    flagged = conditioning.ill_conditioned
    if not flagged.any():
        return conditioning
    # A boolean index, 0-d included, selects the flagged problems along one new leading axis.
    U, s, Vh = np.linalg.svd(np.asarray(H)[flagged])
    sigma = s * np.stack([np.ones(len(s)), np.ones(len(s)), conditioning.determinant_sign[flagged]], -1)
    G = np.swapaxes(np.abs(U), -1, -2) @ entry_rounding(flagged) @ np.abs(np.swapaxes(Vh, -1, -2))  # |u_i|^T E |v_j|
    solve = SOLVE_ROUNDING * EPS * np.asarray(magnitude)[flagged]
    total = np.zeros(len(s))
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, j in ((0, 1), (0, 2), (1, 2)):
            moved = (G[:, i, j] + G[:, j, i] + solve) / (sigma[:, i] + sigma[:, j])
            total += np.where(sigma[:, i] + sigma[:, j] > 0, moved, np.inf) ** 2
    precision = np.full(flagged.shape, np.inf)
    precision[flagged] = np.sqrt(total)
    return dataclasses.replace(conditioning, refined_precision=precision)


def entry_rounding(problem, m: Moments, selected, points: bool = True, directions: bool = True) -> np.ndarray:
    """Bounds on the rounding of each entry of H's point part (`points`) and direction part (`directions`) for
    the `selected` problems (a boolean mask of the batch shape, 0-d for one problem), (k, 3, 3).

    Entry (i, j) of sum b x0 x^T adds terms of absolute sum at most sqrt(sum b x0_i^2 sum b x_j^2) (Cauchy-Schwarz),
    in the moments' frame; the centring correction adds |sum b x0_i| |sum b x_j| / W, the directions
    sqrt(sum a n0_i^2 sum a n_j^2). Each is rounded by the summation depth and four roundings per term.
    """

    def pick(array, item_ndim):
        array = np.asarray(array)
        return np.broadcast_to(array, (*selected.shape, *array.shape[array.ndim - item_ndim :]))[selected]

    total = np.zeros((int(selected.sum()), 3, 3))
    if points:
        scale = np.where(pick(m.scale, 0) > 0, pick(m.scale, 0), 1.0)[:, None, None]
        model = (pick(problem.model_points, 2) - pick(m.model_origin, 1)[:, None]) / scale
        measured = (pick(problem.measured_points, 2) - pick(m.measured_origin, 1)[:, None]) / scale
        weights = pick(problem.point_weights, 1)
        b = weights / weights.max(axis=-1, keepdims=True)
        model_squares = np.sqrt(np.einsum("kn,kni->ki", b, model**2))
        measured_squares = np.sqrt(np.einsum("kn,kni->ki", b, measured**2))
        correction = np.abs(pick(m.model_sum, 1))[:, :, None] * np.abs(pick(m.measured_sum, 1))[:, None, :]
        total += pick(m.point_share, 0)[:, None, None] * (
            model_squares[:, :, None] * measured_squares[:, None, :]
            + correction / pick(m.point_weight, 0)[:, None, None]
        )
    if directions and problem.model_directions.shape[-2]:
        a = pick(problem.direction_weights, 1) * pick(m.direction_scale, 0)[:, None]
        model_squares = np.sqrt(np.einsum("kn,kni->ki", a, pick(problem.model_directions, 2) ** 2))
        measured_squares = np.sqrt(np.einsum("kn,kni->ki", a, pick(problem.measured_directions, 2) ** 2))
        total += model_squares[:, :, None] * measured_squares[:, None, :]
    return (summation_depth(m.features) + 4) * EPS * total


def require_determined(problem, on_degenerate: OnDegenerate = "raise") -> None:
    """Raise DegenerateInputError unless the features determine one rigid transform well enough.

    The translation needs a point; the rotation a unique optimum (see the module notes). Ill-conditioned problems
    raise too, unless `on_degenerate="warn"`, which warns with IllConditionedWarning and lets the estimate run.
    """
    message = check_determined(problem, on_degenerate)
    if message:
        warnings.warn(message, IllConditionedWarning, stacklevel=3)


Within = tuple[tuple[int, ...], np.ndarray]
"""The shape of a batch and ascending flat indices into it: a Problem holding those problems of that batch."""


def check_determined(problem, on_degenerate: OnDegenerate = "raise", within: Within | None = None) -> str | None:
    """`require_determined`'s test: it raises alike, and returns the IllConditionedWarning's message instead of
    issuing it (None if there is none), for a caller that issues it once its estimate has succeeded. With `within`
    the messages name and count the problems in that batch, as a call on the whole batch would."""
    if problem.model_points.shape[-2] == 0:
        raise DegenerateInputError("no points: the translation is not determined without at least one point")
    conditioning = assess_problem(problem)
    undetermined = conditioning.undetermined
    if undetermined.any():
        where = _location(undetermined, problem.batch_shape, within)
        raise DegenerateInputError(_cause(problem, conditioning, undetermined, where, nearly=False))
    ill = conditioning.ill_conditioned
    if not ill.any():
        return None
    worst = float(conditioning.precision[ill].max())
    message = (
        f"{_cause(problem, conditioning, ill, _location(ill, problem.batch_shape, within), nearly=True)}; the data "
        f"fix the rotation only to about {worst:.1g} rad (more than {MAX_IMPRECISION:g})"
    )
    if on_degenerate == "warn":
        size = ill.size if within is None else math.prod(within[0])
        return f"{int(ill.sum())} of {size} problems: {message}" if problem.batch_shape else message
    raise DegenerateInputError(
        f"{message}. Pass on_degenerate='warn' to get the estimate anyway, with an IllConditionedWarning"
    )


def _location(flagged: np.ndarray, batch_shape: tuple[int, ...], within: Within | None) -> str:
    """`batch_location` of the first flagged problem, in the batch `within` names if given."""
    if within is None:
        return batch_location(flagged, batch_shape)
    shape, indices = within
    whole = np.zeros(shape, bool)
    whole.flat[indices[flagged.reshape(-1)]] = True
    return batch_location(whole, shape)


# --- causes -------------------------------------------------------------------------------------------------


def _cause(problem, conditioning: Conditioning, flagged: np.ndarray, where: str, nearly: bool) -> str:
    """Why the first flagged problem's rotation is not fixed (`nearly`: not well fixed): one side's features, the
    weights, a mirror, or the cross-covariance itself; `where` names that problem."""
    index = tuple(int(i) for i in np.argwhere(flagged)[0]) if flagged.ndim else ()
    m = problem.moments
    s = conditioning.singular_values[index]
    almost = "nearly " if nearly else ""
    for side in ("model", "measured"):
        relative_gap = float(conditioning.gap[index] / s[0]) if nearly and s[0] > 0 else 0.0
        if _spans_less_than_a_plane(problem, m, side, index, weighted=True, relative_gap=relative_gap):
            if not _spans_less_than_a_plane(problem, m, side, index, weighted=False, relative_gap=relative_gap):
                return (
                    f"{where}the weights concentrate on {almost}collinear points: weighted, the {side} features "
                    f"{'barely fix' if nearly else 'do not fix'} the rotation about their line, although with equal "
                    f"weights they would"
                )
            if nearly:
                shape, off = "nearly collinear or coincident", "well off their line"
            else:
                shape, off = "collinear or coincident (fewer than three non-collinear points)", "off their line"
            return (
                f"{where}the {side} features {'barely determine' if nearly else 'do not determine'} the rotation: "
                f"the points are {shape} and no direction lies {off}. Add a point off the line or a direction feature"
            )
    relative = ", ".join(f"{v:.3g}" for v in s / s[0]) if s[0] > 0 else "0, 0, 0"
    if conditioning.determinant_sign[index] < 0 and s[1] > conditioning.rounding[index]:
        return (
            f"{where}a reflection of the model fits the measured features better than any rotation, and the two "
            f"smaller singular values of the cross-covariance are {almost}equal (relative singular values "
            f"{relative}), so the best proper rotation is {'barely ' if nearly else 'not '}unique (Umeyama 1991)"
        )
    return (
        f"{where}the cross-covariance of model and measured features {'nearly ' if nearly else ''}has rank below two "
        f"(relative singular values {relative}): the measured features are not a rigid image of the model's, and a "
        f"family of rotations fits them {'almost ' if nearly else ''}equally well"
    )


def _spans_less_than_a_plane(problem, m: Moments, side: str, index: tuple, weighted: bool, relative_gap: float) -> bool:
    """Whether one side's centred points and directions span fewer than two directions: to rounding, or, for an
    ill-conditioned problem (`relative_gap` > 0, the gap of H over s1), nearly enough to explain that gap. With the
    weights as given (scaled as in `Moments`) or with every feature of positive weight weighted alike."""
    scale = max(float(m.scale[index]), np.finfo(float).tiny)
    points = (getattr(problem, f"{side}_points")[index] - getattr(m, f"{side}_origin")[index]) / scale
    directions = getattr(problem, f"{side}_directions")[index]
    b = problem.point_weights[index] / problem.point_weights[index].max()
    a = problem.direction_weights[index] * m.direction_scale[index]
    if weighted:
        b = b * m.point_share[index]
    else:
        b, a = (b > 0).astype(float), (a > 0).astype(float)
    centred = points - b @ points / b.sum() if b.sum() > 0 else points
    scatter = (centred.T * b) @ centred + (directions.T * a) @ directions
    magnitude = float(b @ np.einsum("ni,ni->n", centred, centred)) + float(a.sum())
    values = np.linalg.eigvalsh(scatter)  # ascending
    if values[1] <= rounding_of_sums(len(points) + len(directions), magnitude):
        return True
    # Nearly: this side is within a factor of 10 as close to a line as H is to rank one.
    return bool(relative_gap > 0 and values[0] + values[1] <= 10 * relative_gap * values[2])
