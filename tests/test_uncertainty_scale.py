"""estimators.covariance at every scale the estimators accept (docs/design.md, Secs. 8 and 15): coordinates, weights
and noise from 1e-150 to 1e150 and single weights of 1e200 beside weights of 1, against the sandwich of Sec. 15
computed exactly in rational arithmetic; the exact scaling laws, bit for bit at powers of two; and a clear refusal
where the covariance itself lies outside double precision's range."""

from fractions import Fraction

import numpy as np
import pytest
from rounding import rotation_bound

from rigidbench.estimators import DegenerateInputError, InvalidInputError, covariance
from rigidbench.estimators.geometry import homogeneous, random_rotations


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _scene(n_directions: int = 0) -> dict:
    """Ten points of order one about 2 from the model origin, unequal weights, a per-axis point sigma."""
    rng = np.random.default_rng(2150)
    inputs = {
        "model_points": rng.uniform(-1, 1, (10, 3)) + 2 * _unit(rng.standard_normal(3)),
        "transform": homogeneous(random_rotations(rng), rng.uniform(-3, 3, 3)),
        "point_weights": rng.uniform(0.5, 2, 10),
        "point_sigma": rng.uniform(0.05, 0.1, 3),
    }
    if n_directions:
        inputs |= {
            "model_directions": _unit(rng.standard_normal((n_directions, 3))),
            "direction_weights": rng.uniform(0.5, 2, n_directions),
            "direction_sigma": rng.uniform(0.01, 0.02, 3),
        }
    return inputs


def _coordinates_times(k: float, n_directions: int = 0) -> dict:
    # Coordinates and point sigma times k; with directions also point weights times k^-2, so that the point and
    # direction terms of the cost keep their balance: the rotation's covariance stays, the translation's is k^2 x.
    inputs = _scene(n_directions)
    inputs |= {"model_points": k * inputs["model_points"], "point_sigma": k * inputs["point_sigma"]}
    if n_directions:
        inputs["point_weights"] = inputs["point_weights"] / k**2
    return inputs


def _weights_times(c: float, n_directions: int = 0) -> dict:
    inputs = _scene(n_directions)
    inputs["point_weights"] = c * inputs["point_weights"]
    if n_directions:
        inputs["direction_weights"] = c * inputs["direction_weights"]
    return inputs


def _one_weight(weight: float, where: tuple[int, ...] = (3,), n_directions: int = 0) -> dict:
    # The heavy points pin the translation and sit at the centroid, so their levers about it are ~1 / weight: the
    # sums of b^2 |lever|^2 that the rotation's noise needs are ~1e-400 and ~1e-200, outside double precision.
    inputs = _scene(n_directions)
    weights = np.ones(10)
    weights[list(where)] = weight
    return inputs | {"point_weights": weights}


EXTREMES = {  # the cases of issue 21 first
    "coordinates-1e-60": _coordinates_times(1e-60),
    "coordinates-1e80": _coordinates_times(1e80),
    "weights-1e-170": _weights_times(1e-170),
    "weights-1e170": _weights_times(1e170),
    "one-weight-1e200": _one_weight(1e200),
    "coordinates-1e-150": _coordinates_times(1e-150),
    "coordinates-1e150": _coordinates_times(1e150),
    "coordinates-1e-150-with-directions": _coordinates_times(1e-150, n_directions=4),
    "coordinates-1e150-with-directions": _coordinates_times(1e150, n_directions=4),
    "weights-1e-150-with-directions": _weights_times(1e-150, n_directions=4),
    "weights-1e150-with-directions": _weights_times(1e150, n_directions=4),
    "one-weight-1e100-with-directions": _one_weight(1e100, n_directions=2),
    "one-weight-1e-200": _one_weight(1e-200),
}


# The exact sandwich: every float input is a rational number, and so is H^-1 N H^-1 of them (Sec. 15), computed
# here from the explicit Jacobians at the given origin, independently of the implementation's centroid frame.


def _fractions(a) -> list:
    return [_fractions(v) for v in a] if np.ndim(a) else Fraction(float(a))


def _product(*matrices: list) -> list:
    out = matrices[0]
    for m in matrices[1:]:
        out = [[sum(r[k] * m[k][j] for k in range(len(m))) for j in range(len(m[0]))] for r in out]
    return out


def _transpose(m: list) -> list:
    return [list(r) for r in zip(*m, strict=True)]


def _inverse(m: list) -> list:
    """Gauss-Jordan elimination, exact."""
    n = len(m)
    a = [list(r) + [Fraction(int(i == j)) for j in range(n)] for i, r in enumerate(m)]
    for c in range(n):
        pivot = next(r for r in range(c, n) if a[r][c] != 0)
        a[c], a[pivot] = a[pivot], a[c]
        a[c] = [v / a[c][c] for v in a[c]]
        for r in range(n):
            if r != c and a[r][c] != 0:
                a[r] = [v - a[r][c] * w for v, w in zip(a[r], a[c], strict=True)]
    return [r[n:] for r in a]


def _skew(v: list) -> list:
    zero = Fraction(0)
    return [[zero, -v[2], v[1]], [v[2], zero, -v[0]], [-v[1], v[0], zero]]


def _jacobian(lever: list, translation: bool) -> list:
    """[-[lever]x, I] for a point, [-[n]x, 0] for a direction."""
    return [
        [-v for v in row] + [Fraction(int(translation and i == j)) for j in range(3)]
        for i, row in enumerate(_skew(lever))
    ]


def _add_sandwich_terms(H: list, N: list, levers, weights, variance, translation: bool) -> None:
    S = [[variance[i] if i == j else Fraction(0) for j in range(3)] for i in range(3)]
    for lever, weight in zip(levers, weights, strict=True):
        J = _jacobian(lever, translation)
        JJ, JSJ = _product(_transpose(J), J), _product(_transpose(J), S, J)
        for i in range(6):
            for j in range(6):
                H[i][j] += weight * JJ[i][j]
                N[i][j] += weight**2 * JSJ[i][j]


class Exact:
    """The exact covariance of `inputs`, and the conditioning that bounds how far rounding may move it."""

    def __init__(self, inputs: dict) -> None:
        R = _fractions(inputs["transform"][:3, :3])
        points = _fractions(inputs["model_points"])
        weights = _fractions(inputs["point_weights"])
        directions = _fractions(inputs.get("model_directions", np.zeros((0, 3))))
        direction_weights = _fractions(inputs.get("direction_weights", np.ones(len(directions))))
        variance = [s**2 for s in _fractions(np.broadcast_to(inputs["point_sigma"], 3))]
        direction_variance = [s**2 for s in _fractions(np.broadcast_to(inputs.get("direction_sigma", 0.0), 3))]

        def rotate(v):
            return [sum(R[i][k] * v[k] for k in range(3)) for i in range(3)]

        zero = [[Fraction(0)] * 6 for _ in range(6)]
        H, N = [list(r) for r in zero], [list(r) for r in zero]
        _add_sandwich_terms(H, N, [rotate(p) for p in points], weights, variance, translation=True)
        _add_sandwich_terms(H, N, [rotate(d) for d in directions], direction_weights, direction_variance, False)
        inverse = _inverse(H)
        self.covariance = _product(inverse, N, inverse)
        # The same about the weighted centroid c0: dt_c = dt - [R c0]x delta, x_c = A^-1 x; H_r its rotation block.
        total = sum(weights)
        centroid = [sum(b * p[i] for b, p in zip(weights, points, strict=True)) / total for i in range(3)]
        shift = [list(r) for r in zero]
        for i in range(6):
            shift[i][i] = Fraction(1)
        for i, row in enumerate(_skew(rotate(centroid))):
            shift[3 + i][:3] = row
        back = [list(r) for r in shift]
        for i in range(3):
            back[3 + i][:3] = [-v for v in shift[3 + i][:3]]
        self.shift = shift
        self.centred = _product(back, self.covariance, _transpose(back))
        H_r, N_r = [list(r[:6]) for r in zero], [list(r[:6]) for r in zero]
        levers = [rotate([p[i] - centroid[i] for i in range(3)]) for p in points]
        _add_sandwich_terms(H_r, N_r, levers, weights, variance, translation=True)
        _add_sandwich_terms(H_r, N_r, [rotate(d) for d in directions], direction_weights, direction_variance, False)
        self.rotation_information = [r[:3] for r in H_r[:3]]
        self.features = len(points) + len(directions)
        self.sigma_ratio = max(
            float(max(v) / min(v)) for v in (variance, direction_variance) if min(v) > 0
        )  # how far a per-axis noise may shrink a sum of positive semidefinite terms below its terms

    def bound(self) -> float:
        """How far rounding may move an entry, relative to sqrt(C_ii C_jj) of the exact C.

        The implementation's sums are of positive semidefinite terms in a frame where everything is of order one
        (powers of two exactly; centring about the reference point and the centroid costs a few eps), so each errs
        by gamma_n relative (Higham 2002, Sec. 3.1), up to the noise's anisotropy; the sandwich H_r^-1 N H_r^-1
        turns relative errors d of H_r and N into at most (2 cond(H_r) + cond(H_r)^2) d <= 3 cond(H_r)^2 d
        normwise, and |C_ij| <= sqrt(C_ii C_jj) reads a normwise error of a centroid-frame block entrywise through
        that block's condition. The shift to the given origin amplifies it where it cancels: by
        g_i = (sum_k |A_ik| sqrt(C_c,kk))^2 / C_ii.
        """
        C_c = self.centred
        blocks = [[r[s] for r in C_c[s]] for s in (slice(0, 3), slice(3, 6))]
        cancellation = max(
            sum(np.sqrt(float(self.shift[i][k] ** 2 * C_c[k][k] / self.covariance[i][i])) for k in range(6)) ** 2
            for i in range(6)
        )
        kappa = 3 * _condition(self.rotation_information) ** 2 * max(map(_condition, blocks)) * cancellation
        return float(rotation_bound(self.features, kappa * self.sigma_ratio))

    def error(self, actual: np.ndarray) -> float:
        """max |C_ij - C*_ij| / sqrt(C*_ii C*_jj), computed exactly."""
        C = self.covariance
        return max(
            np.sqrt(float((Fraction(float(actual[i, j])) - C[i][j]) ** 2 / (C[i][i] * C[j][j])))
            for i in range(6)
            for j in range(6)
        )


def _condition(m: list) -> float:
    largest = max(abs(v) for r in m for v in r)
    return float(np.linalg.cond(np.array([[float(v / largest) for v in r] for r in m])))


@pytest.mark.parametrize("inputs", list(EXTREMES.values()), ids=list(EXTREMES))
def test_extreme_scales_give_the_exact_covariance_to_rounding(inputs):
    exact = Exact(inputs)
    cov = covariance(**inputs)
    assert np.isfinite(cov).all()
    assert exact.error(cov) <= exact.bound(), f"{exact.error(cov):.3g} against a rounding bound {exact.bound():.3g}"


# Scaling laws. Powers of two scale every number exactly, so the implementation, which carries its sums as
# mantissas with powers of two, must give the same bits mapped by the law.


@pytest.mark.parametrize("m", [-500, -199, 200, 500])  # 2^500 ~ 3e150
@pytest.mark.parametrize("n_directions", [0, 4])
def test_scaling_the_coordinates_scales_the_translation_exactly(m, n_directions):
    inputs = _scene(n_directions)
    k = 2.0**m
    scaled = _coordinates_times(k, n_directions)
    D = np.diag([1.0, 1, 1, k, k, k])
    np.testing.assert_array_equal(covariance(**scaled), D @ covariance(**inputs) @ D)


@pytest.mark.parametrize("m", [-1000, -560, 560, 1000])  # 2^1000 ~ 1e301, 2^560 ~ 4e168
@pytest.mark.parametrize("n_directions", [0, 4])
def test_scaling_all_weights_leaves_the_covariance_exactly(m, n_directions):
    inputs = _scene(n_directions)
    np.testing.assert_array_equal(covariance(**_weights_times(2.0**m, n_directions)), covariance(**inputs))


@pytest.mark.parametrize("m", [-500, 500])
def test_scaling_all_sigmas_scales_the_covariance_exactly(m):
    inputs = _scene(n_directions=4)
    k = 2.0**m
    scaled = inputs | {"point_sigma": k * inputs["point_sigma"], "direction_sigma": k * inputs["direction_sigma"]}
    np.testing.assert_array_equal(covariance(**scaled), k**2 * covariance(**inputs))


# Where the answer itself is not a double: refused, never returned as infinity, NaN or zero.

OUT_OF_RANGE = {
    # Rotation variances ~ (sigma / spread)^2 / N: 1e400 here.
    "too-large": _scene() | {"model_points": 1e-200 * _scene()["model_points"], "point_sigma": 1.0},
    # Translation variances ~ sigma^2 / N: 1e-321 here, a subnormal number with two digits.
    "too-small": _coordinates_times(1e-160),
}


@pytest.mark.parametrize("inputs", list(OUT_OF_RANGE.values()), ids=list(OUT_OF_RANGE))
def test_a_covariance_outside_double_precision_is_refused(inputs):
    with pytest.raises(InvalidInputError, match="the covariance lies outside double precision's range"):
        covariance(**inputs)


def test_weights_that_concentrate_on_two_points_are_degenerate():
    # Two weights of 1e200 leave the rotation about their line to the other points' share, 1e-200 of the rest:
    # far below INFORMATION_GAP, so no finite covariance (an error of the documented kind, not a LinAlgError).
    with pytest.raises(DegenerateInputError, match="weights that concentrate on points of one line"):
        covariance(**_one_weight(1e200, where=(2, 7)))


def test_no_noise_gives_zero_at_any_scale():
    inputs = OUT_OF_RANGE["too-large"] | {"point_sigma": 0.0}
    np.testing.assert_array_equal(covariance(**inputs), np.zeros((6, 6)))


def test_a_batch_names_the_problem_whose_covariance_is_out_of_range():
    inputs = _scene()
    points = np.stack([inputs["model_points"], 1e-200 * inputs["model_points"]])
    with pytest.raises(InvalidInputError, match=r"problem \(1,\) of a batch of shape \(2,\): the covariance lies"):
        covariance(**inputs | {"model_points": points, "point_sigma": 1.0})
