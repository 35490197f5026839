"""The moments of one problem in compiled code: the same scale-free statistics as `estimators.moments`, in one pass.

One pass over the points gives, about the reference point (the heaviest point, the first for equal weights), the
weighted sums, squares and cross-products and the extent L; a coordinate that is NaN or infinite, or whose
difference from the reference overflows, leaves a sum that is not finite, so the same pass validates the values.
The sums are then divided by L and L^2 (as the numpy path does for equal weights): exact in the frame of
`Moments`, to rounding, wherever the unscaled sums stay in double precision's normal range, which is checked;
problems outside it (extents beyond `moments.SAFE_SCALE`, weights spanning more than `WEIGHT_RANGE`) go to the
numpy path, which scales the coordinates first. Problems whose centroid is far from the reference point are
summed again about the centroid, as in `Moments.of`.

The points are summed in chunks of `CHUNK` whose partial sums are added in order: a fixed tree, so a large cloud
summed by several threads (`point_sums_parallel`) gives exactly the serial result, on any number of threads.

A problem's statistics are a vector laid out by the offsets below; `fill` returns False where the problem must go
to the numpy path (invalid or extreme input), which then raises the named error or computes the reference answer.
"""

import math

import numpy as np
from numba import njit, prange

from .. import moments, problem

# Offsets into a moments vector: the fields of `Moments` for one problem.
WEIGHT = 0  # W = sum b
MODEL_ORIGIN = 1  # o0 (3)
MEASURED_ORIGIN = 4  # o (3)
SCALE = 7  # L
MODEL_SUM = 8  # sum b x0 (3)
MEASURED_SUM = 11  # sum b x (3)
MODEL_SQUARE = 14  # sum b |x0|^2
MEASURED_SQUARE = 15  # sum b |x|^2
CROSS = 16  # sum b x0 x^T, row-major (9)
POINT_SHARE = 25
DIRECTION_SCALE = 26
DIRECTION_CROSS = 27  # sum a n0 n^T, row-major (9)
DIRECTION_WEIGHT = 36  # sum a
FEATURES = 37
SIZE = 38

# A chunk's partial sums: W, sum x0 (3), sum x (3), sum |x0|^2, sum |x|^2, sum x0 x^T (9), then the extent.
PARTIAL = 19
PARTIAL_EXTENT = 18
CHUNK = moments.CHUNK

WEIGHT_RANGE = 1e-80
"""Unequal weights are summed unscaled only when every positive weight is at least this fraction of the largest:
with extents in SAFE_SCALE the weighted squares then stay far above the subnormal range."""

PARALLEL_POINTS = 1 << 17
"""From this many points a single problem's sums are split over threads."""

LOW_SCALE, HIGH_SCALE = moments.SAFE_SCALE
FAR = moments.FAR_FROM_REFERENCE
UNIT_TOLERANCE = problem.DIRECTION_UNIT_TOLERANCE


@njit
def _chunk_sums(model, measured, weights, inverse_max, o0, o, lo, hi, part) -> None:
    """Partial sums of points lo..hi about (o0, o); weights empty means every weight is 1."""
    if weights.shape[0] == 0:
        _uniform_chunk(model, measured, o0[0], o0[1], o0[2], o[0], o[1], o[2], lo, hi, part)
    else:
        _weighted_chunk(model, measured, weights, inverse_max, o0[0], o0[1], o0[2], o[0], o[1], o[2], lo, hi, part)


# Two loops, not one with weights of 1: equal weights are the common case, and their loop saves ten products a point.
@njit(inline="always")
def _uniform_chunk(model, measured, o0x, o0y, o0z, ox, oy, oz, lo, hi, part) -> None:
    s0x = s0y = s0z = sx = sy = sz = q0 = q = 0.0
    c00 = c01 = c02 = c10 = c11 = c12 = c20 = c21 = c22 = 0.0
    extent = 0.0
    for i in range(lo, hi):
        a, b, c = model[i, 0] - o0x, model[i, 1] - o0y, model[i, 2] - o0z
        d, e, f = measured[i, 0] - ox, measured[i, 1] - oy, measured[i, 2] - oz
        s0x += a
        s0y += b
        s0z += c
        sx += d
        sy += e
        sz += f
        q0 += a * a + b * b + c * c
        q += d * d + e * e + f * f
        c00 += a * d
        c01 += a * e
        c02 += a * f
        c10 += b * d
        c11 += b * e
        c12 += b * f
        c20 += c * d
        c21 += c * e
        c22 += c * f
        extent = max(extent, max(max(abs(a), abs(b)), max(abs(c), max(max(abs(d), abs(e)), abs(f)))))
    sums = (float(hi - lo), s0x, s0y, s0z, sx, sy, sz, q0, q, c00, c01, c02, c10, c11, c12, c20, c21, c22, extent)
    _store_partial(part, sums)


@njit(inline="always")
def _weighted_chunk(model, measured, weights, inverse_max, o0x, o0y, o0z, ox, oy, oz, lo, hi, part) -> None:
    w_sum = s0x = s0y = s0z = sx = sy = sz = q0 = q = 0.0
    c00 = c01 = c02 = c10 = c11 = c12 = c20 = c21 = c22 = 0.0
    extent = 0.0
    for i in range(lo, hi):
        a, b, c = model[i, 0] - o0x, model[i, 1] - o0y, model[i, 2] - o0z
        d, e, f = measured[i, 0] - ox, measured[i, 1] - oy, measured[i, 2] - oz
        beta = weights[i] * inverse_max
        w_sum += beta
        # Each weight multiplies first, so that a weightless point adds 0 (or NaN if it is not finite).
        ba, bb, bc = beta * a, beta * b, beta * c
        s0x += ba
        s0y += bb
        s0z += bc
        sx += beta * d
        sy += beta * e
        sz += beta * f
        q0 += ba * a + bb * b + bc * c
        q += beta * d * d + beta * e * e + beta * f * f
        c00 += ba * d
        c01 += ba * e
        c02 += ba * f
        c10 += bb * d
        c11 += bb * e
        c12 += bb * f
        c20 += bc * d
        c21 += bc * e
        c22 += bc * f
        if beta > 0:  # points without weight do not set the scale
            extent = max(extent, max(max(abs(a), abs(b)), max(abs(c), max(max(abs(d), abs(e)), abs(f)))))
    sums = (w_sum, s0x, s0y, s0z, sx, sy, sz, q0, q, c00, c01, c02, c10, c11, c12, c20, c21, c22, extent)
    _store_partial(part, sums)


@njit(inline="always")
def _store_partial(part, values) -> None:
    for j in range(PARTIAL):
        part[j] = values[j]


@njit(inline="always")
def _combine(parts, total) -> None:
    total[:] = 0.0
    for k in range(parts.shape[0]):
        for j in range(PARTIAL_EXTENT):
            total[j] += parts[k, j]
        total[PARTIAL_EXTENT] = max(total[PARTIAL_EXTENT], parts[k, PARTIAL_EXTENT])


@njit
def point_sums(model, measured, weights, inverse_max, o0, o, total) -> None:
    """The point sums of one problem about (o0, o), chunk by chunk (see the module notes)."""
    n = model.shape[0]
    if n <= CHUNK:  # one chunk: its partial sums are the total
        _chunk_sums(model, measured, weights, inverse_max, o0, o, 0, n, total)
        return
    chunks = (n + CHUNK - 1) // CHUNK
    parts = np.empty((chunks, PARTIAL))
    for k in range(chunks):
        _chunk_sums(model, measured, weights, inverse_max, o0, o, k * CHUNK, min(n, (k + 1) * CHUNK), parts[k])
    _combine(parts, total)


@njit(parallel=True)
def point_sums_parallel(model, measured, weights, inverse_max, o0, o, total) -> None:
    """`point_sums` with the chunks spread over threads: the same chunks, added in the same order."""
    n = model.shape[0]
    chunks = max(1, (n + CHUNK - 1) // CHUNK)
    parts = np.empty((chunks, PARTIAL))
    for k in prange(chunks):
        _chunk_sums(model, measured, weights, inverse_max, o0, o, k * CHUNK, min(n, (k + 1) * CHUNK), parts[k])
    _combine(parts, total)


@njit
def _point_sums(model, measured, weights, inverse_max, o0, o, total, parallel) -> None:
    if parallel:
        point_sums_parallel(model, measured, weights, inverse_max, o0, o, total)
    else:
        point_sums(model, measured, weights, inverse_max, o0, o, total)


@njit(inline="always")
def _weights_summary(weights) -> tuple[bool, int, float, float, float]:
    """(valid, index of the first largest, largest, smallest, smallest positive) of point weights; invalid if any
    is negative or not finite, or all are zero."""
    heaviest, largest, smallest, smallest_positive = 0, -1.0, np.inf, np.inf
    for i in range(weights.shape[0]):
        w = weights[i]
        if not (0 <= w < np.inf):
            return False, 0, 0.0, 0.0, 0.0
        if w > largest:
            heaviest, largest = i, w
        smallest = min(smallest, w)
        if w > 0:
            smallest_positive = min(smallest_positive, w)
    return largest > 0, heaviest, largest, smallest, smallest_positive


@njit
def fill(model, measured, weights, model_directions, measured_directions, direction_weights, out, parallel) -> bool:
    """The moments vector of one problem into `out`; False if the problem must go to the numpy path.

    `weights` (N,) or empty for equal weights; `direction_weights` (M,) or empty for equal ones; with
    `parallel` the point sums run on threads (the same result).
    """
    n = model.shape[0]
    if n == 0:
        return False
    if weights.shape[0] == 0:
        heaviest, largest = 0, 1.0
    else:
        valid, heaviest, largest, smallest, smallest_positive = _weights_summary(weights)
        if not valid or smallest_positive < WEIGHT_RANGE * largest:
            return False
        if smallest == largest:  # equal weights: b = 1 exactly, as the numpy path takes them
            weights = weights[:0]
    o0, o = model[heaviest], measured[heaviest]
    total = np.empty(PARTIAL)
    _point_sums(model, measured, weights, 1 / largest, o0, o, total, parallel)
    for j in range(PARTIAL):
        if not math.isfinite(total[j]):
            return False  # NaN or infinite coordinates, or differences that overflow
    scale = total[PARTIAL_EXTENT]
    if not LOW_SCALE < scale < HIGH_SCALE:
        return False
    _store(total, o0, o, scale, out)
    if _far_from_reference(out):  # again about the centroids, with the same scale
        c0 = o0 + scale * out[MODEL_SUM : MODEL_SUM + 3] / out[WEIGHT]
        c = o + scale * out[MEASURED_SUM : MEASURED_SUM + 3] / out[WEIGHT]
        _point_sums(model, measured, weights, 1 / largest, c0, c, total, parallel)
        _store(total, c0, c, scale, out)
    m = model_directions.shape[0]
    out[DIRECTION_CROSS : DIRECTION_CROSS + 9] = 0.0
    out[FEATURES] = n + m
    if m == 0:  # then the points' share is exactly 1 (`Moments._about`)
        out[POINT_SHARE], out[DIRECTION_SCALE], out[DIRECTION_WEIGHT] = 1.0, 0.0, 0.0
        return True
    # The point and direction terms scaled by the larger of b_max L^2 and a_max, in logarithms (`Moments._about`).
    a_max = 0.0
    for k in range(m):
        a = direction_weights[k] if direction_weights.shape[0] else 1.0
        if not (0 <= a < np.inf):
            return False
        a_max = max(a_max, a)
    if m and a_max == 0:
        return False
    log_points = math.log(largest) + 2 * math.log(scale)
    log_directions = math.log(a_max) if a_max > 0 else -np.inf
    log_total = max(log_points, log_directions)
    out[POINT_SHARE] = math.exp(log_points - log_total)
    direction_scale = math.exp(log_directions - log_total) / a_max if a_max > 0 else 0.0
    out[DIRECTION_SCALE] = direction_scale
    out[DIRECTION_WEIGHT] = 0.0
    part = np.empty(10)  # a chunk's sum a n0 n^T and sum a, added to the totals in order (CHUNK)
    for start in range(0, m, CHUNK):
        part[:] = 0.0
        for k in range(start, min(m, start + CHUNK)):
            a = (direction_weights[k] if direction_weights.shape[0] else 1.0) * direction_scale
            n0, n1 = model_directions[k], measured_directions[k]
            for v in (n0, n1):
                if not (math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])):
                    return False
                if a > 0 and abs(math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) - 1) > UNIT_TOLERANCE:
                    return False
            for i in range(3):
                for j in range(3):
                    part[3 * i + j] += a * n0[i] * n1[j]
            part[9] += a
        for j in range(9):
            out[DIRECTION_CROSS + j] += part[j]
        out[DIRECTION_WEIGHT] += part[9]
    return True


@njit(inline="always")
def _store(total, o0, o, scale, out) -> None:
    """The combined sums, divided by L and L^2, into the moments vector."""
    out[WEIGHT] = total[0]
    out[SCALE] = scale
    square = scale * scale
    for i in range(3):
        out[MODEL_ORIGIN + i] = o0[i]
        out[MEASURED_ORIGIN + i] = o[i]
        out[MODEL_SUM + i] = total[1 + i] / scale
        out[MEASURED_SUM + i] = total[4 + i] / scale
    out[MODEL_SQUARE] = total[7] / square
    out[MEASURED_SQUARE] = total[8] / square
    for j in range(9):
        out[CROSS + j] = total[9 + j] / square


@njit(inline="always")
def _far_from_reference(out) -> bool:
    """`Moments._far_from_reference`: a centroid further from the reference than FAR times the spread."""
    w = out[WEIGHT]
    for total, square in ((MODEL_SUM, MODEL_SQUARE), (MEASURED_SUM, MEASURED_SQUARE)):
        centroid = (out[total] ** 2 + out[total + 1] ** 2 + out[total + 2] ** 2) / (w * w)
        if centroid > FAR * (out[square] / w - centroid):
            return True
    return False


# --- the quantities the solvers read (`Moments` properties) --------------------------------------------------


@njit(inline="always")
def centred_cross(m) -> np.ndarray:
    """point_share sum b (x0 - c0)(x - c)^T."""
    H = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            correction = m[MODEL_SUM + i] * m[MEASURED_SUM + j] / m[WEIGHT]
            H[i, j] = m[POINT_SHARE] * (m[CROSS + 3 * i + j] - correction)
    return H


@njit(inline="always")
def cross_covariance(m) -> np.ndarray:
    """H = centred cross plus sum a n0 n^T."""
    H = centred_cross(m)
    for i in range(3):
        for j in range(3):
            H[i, j] += m[DIRECTION_CROSS + 3 * i + j]
    return H


@njit(inline="always")
def cross_magnitude(m) -> float:
    """`Moments.cross_magnitude`: a bound on the sum of |terms| of any entry of H."""
    points = math.sqrt(m[MODEL_SQUARE]) * math.sqrt(m[MEASURED_SQUARE])
    model_norm = math.sqrt(m[MODEL_SUM] ** 2 + m[MODEL_SUM + 1] ** 2 + m[MODEL_SUM + 2] ** 2)
    measured_norm = math.sqrt(m[MEASURED_SUM] ** 2 + m[MEASURED_SUM + 1] ** 2 + m[MEASURED_SUM + 2] ** 2)
    return m[POINT_SHARE] * (points + model_norm * measured_norm / m[WEIGHT]) + m[DIRECTION_WEIGHT]


@njit(inline="always")
def direction_cross(m) -> np.ndarray:
    return m[DIRECTION_CROSS : DIRECTION_CROSS + 9].copy().reshape((3, 3))


@njit(inline="always")
def centroids(m) -> tuple[np.ndarray, np.ndarray]:
    """(model centroid, measured centroid) in the given units."""
    w, scale = m[WEIGHT], m[SCALE]
    model = m[MODEL_ORIGIN : MODEL_ORIGIN + 3] + scale * m[MODEL_SUM : MODEL_SUM + 3] / w
    measured = m[MEASURED_ORIGIN : MEASURED_ORIGIN + 3] + scale * m[MEASURED_SUM : MEASURED_SUM + 3] / w
    return model, measured
