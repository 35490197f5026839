"""Running a readings experiment: Table 3's distribution under every (aggregation, origin, sampling) reading.

The first-order model (docs/design.md, Sec. 15). With points only and equal weights, write q_i = R p_i for the
rotated model points of a set, q_bar their mean and S their centred scatter. To first order an estimate's rotation
error is a rotation vector w ~ N(0, sigma^2 (tr(S) I - S)^-1) in the measured frame, its translation error
n_bar + q_bar x w with n_bar ~ N(0, sigma^2 / N I) the mean noise, independent of w; its rotation angle's error is
u . w, u the rotation axis. Moving the model's origin to o replaces q_bar by R (p_bar - o) and changes nothing
else, so one simulation of (w, n_bar) per draw gives every origin, and the sets' scatter of them every aggregation.
The full Monte Carlo check moves the origin exactly: t' = t + R o for every estimate (R, t).
"""

import numpy as np
from scipy import stats

from rigidbench import estimators

from ... import paper_values, scenes
from ...experiment import Experiment
from ...table3.draws import distinct_vertex_sets
from ...table3.features import theta_fall
from ...table3.limits import probability_mean_sd_at_most, protocol_limits, with_holm
from ...table3.origins import box_origins
from ...table3.protocol import PARAMETERS
from ...table3.statistics import CONFIDENCE, estimated_parameters
from . import AGGREGATIONS, METHODS, ORIGINS, SAMPLINGS

MODEL_STREAM, EXACT_STREAM = 5, 6  # generators (seed, 5 or 6, sampling, N), apart from every other experiment's
CHUNK_REPLICATIONS = 2000  # first-order replications simulated at once (about 100 MB)
ALPHA = 1 - CONFIDENCE


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per sampling (every aggregation, origin and size of it), and one for the limits."""
    return [*((sampling,) for sampling in SAMPLINGS), ("limits",)]


def origins(vertices: np.ndarray) -> dict[str, np.ndarray]:
    """Each origin of `ORIGINS` in the stand-in's coordinates (whose origin is its lowest box corner)."""
    at = box_origins(vertices)
    return {name: at[name] for name in ORIGINS}


def draw_sets(rng: np.random.Generator, vertices: np.ndarray, n: int, count: int, sampling: str) -> np.ndarray:
    """(count, n, 3): sets of n vertices, distinct or drawn with replacement. A set that does not fix the rotation
    (its points on one line) is drawn again, as an experimenter would; distinct vertices of the stand-in never are."""
    if sampling == "without":
        return distinct_vertex_sets(rng, vertices, n, count)
    sets = vertices[rng.integers(0, len(vertices), (count, n))]
    while (bad := np.flatnonzero(~_fixes_rotation(sets))).size:
        sets[bad] = vertices[rng.integers(0, len(vertices), (len(bad), n))]
    return sets


def _fixes_rotation(sets: np.ndarray) -> np.ndarray:
    centred = sets - sets.mean(axis=-2, keepdims=True)
    singular = np.linalg.svd(centred, compute_uv=False)
    return singular[..., 1] > 1e-9 * singular[..., 0]  # two directions of spread, or the line's axis is free


def rotation_covariance(sets: np.ndarray, R: np.ndarray, sigma: float) -> np.ndarray:
    """(..., 3, 3): the first-order covariance of the rotation vector, sigma^2 (tr(S) I - S)^-1 for the centred
    scatter S of the rotated points (the points-only, equal-weight case of `estimators.covariance`)."""
    rotated = (sets - sets.mean(axis=-2, keepdims=True)) @ R.T
    scatter = np.swapaxes(rotated, -1, -2) @ rotated
    inertia = np.trace(scatter, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - scatter
    return sigma**2 * np.linalg.inv(inertia)


def _cross_rows(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3): [v]x, the matrix of v x ."""
    zero = np.zeros(v.shape[:-1])
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


def _cross_weights(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, F), (9, 3) each, for B = [b]x: with C and H batches of 3x3 matrices flattened to 9,
    (C @ E)_j = sum_k B_jk C_jk and (H @ F)_j = (B H B^T)_jj, so a whole batch is weighed in one product."""
    B = _cross_rows(b)
    E = np.zeros((3, 3, 3))
    for j in range(3):
        E[j, :, j] = B[j]
    return E.reshape(9, 3), np.einsum("jk,jl->klj", B, B).reshape(9, 3)


def set_statistics(rng: np.random.Generator, sets: np.ndarray, R: np.ndarray, sigma: float, draws: int):
    """(scatter (..., 6, 6), mean (..., 6)) of each set's draws of (w, g), g = n_bar + a x w the translation
    error with the origin at the stand-in's own (a = R p_bar), about their mean.

    The scatter of `draws` Gaussian 6-vectors about their mean is Wishart with draws - 1 degrees of freedom and
    independent of the mean, so both are drawn directly (the scatter by Bartlett's decomposition: 21 numbers
    instead of 6 x draws)."""
    n, batch = sets.shape[-2], sets.shape[:-2]
    rotation = rotation_covariance(sets, R, sigma)
    lever = _cross_rows(sets.mean(axis=-2) @ R.T)
    covariance = np.zeros((*batch, 6, 6))
    covariance[..., :3, :3] = rotation
    covariance[..., 3:, :3] = lever @ rotation
    covariance[..., :3, 3:] = np.swapaxes(covariance[..., 3:, :3], -1, -2)
    covariance[..., 3:, 3:] = sigma**2 / n * np.eye(3) + lever @ rotation @ np.swapaxes(lever, -1, -2)
    root = np.linalg.cholesky(covariance)
    if draws <= 6:  # fewer degrees of freedom than dimensions: the Wishart law is singular, draw the draws
        errors = rng.standard_normal((*batch, draws, 6)) @ np.swapaxes(root, -1, -2)
        centred = errors - errors.mean(axis=-2, keepdims=True)
        return np.swapaxes(centred, -1, -2) @ centred, errors.mean(axis=-2)
    bartlett = np.tril(rng.standard_normal((*batch, 6, 6)), -1)
    bartlett[..., np.arange(6), np.arange(6)] = np.sqrt(rng.chisquare(draws - 1 - np.arange(6), (*batch, 6)))
    factor = root @ bartlett
    mean = (root @ rng.standard_normal((*batch, 6, 1)))[..., 0] / np.sqrt(draws)
    return factor @ np.swapaxes(factor, -1, -2), mean


def aggregates(squares: np.ndarray, means: np.ndarray, draws: int) -> dict[str, np.ndarray]:
    """Every aggregation's value (..., 4) from each set's sum of squared deviations and mean (..., sets, 4)."""
    squares = np.ascontiguousarray(np.moveaxis(squares, -2, -1))  # sets last: the reductions run along memory
    means = np.moveaxis(means, -2, -1)
    set_sd = np.sqrt(squares / (draws - 1))
    sets = squares.shape[-1]
    between = ((means - means.mean(axis=-1, keepdims=True)) ** 2).sum(axis=-1)
    return {
        "mean_sd_ddof1": set_sd.mean(axis=-1),
        "mean_sd_ddof0": set_sd.mean(axis=-1) * np.sqrt((draws - 1) / draws),
        "median_sd": np.median(set_sd, axis=-1),
        "single_set": set_sd[..., 0],
        "pooled": np.sqrt((squares.sum(axis=-1) + draws * between) / (sets * draws - 1)),
        "rms_sd": np.sqrt(squares.mean(axis=-1) / (draws - 1)),
    }


def first_order_aggregates(experiment: Experiment, n: int, sampling: str) -> dict[tuple[str, str], np.ndarray]:
    """{(aggregation, origin): (replications, 4)} from first-order replications of the protocol at N = n."""
    settings = experiment.settings
    sets, draws, sigma = settings.trials.point_sets, settings.trials.noise_draws, settings.noise.sigma
    vertices = scenes.model_of(settings.scene).vertices
    R, axis = _motion(experiment)
    rng = scenes.rng_for(experiment, MODEL_STREAM, SAMPLINGS.index(sampling), n)
    parts: dict[tuple[str, str], list[np.ndarray]] = {}
    at = origins(vertices)
    b = np.array([R @ o for o in at.values()])  # (origins, 3)
    weights = [_cross_weights(v) for v in b]
    E, F = (np.concatenate([w[k] for w in weights], axis=1) for k in (0, 1))  # (9, origins x 3)
    B = np.concatenate([_cross_rows(v).T for v in b], axis=1)  # (3, origins x 3): w @ B is every b x w
    total = settings.readings.replications
    for start in range(0, total, CHUNK_REPLICATIONS):
        count = min(CHUNK_REPLICATIONS, total - start)
        chosen = draw_sets(rng, vertices, n, count * sets, sampling).reshape(count, sets, n, 3)
        scatter, mean = set_statistics(rng, chosen, R, sigma, draws)
        w_squares, wg = scatter[..., :3, :3].reshape(count, sets, 9), scatter[..., 3:, :3].reshape(count, sets, 9)
        g_squares = np.diagonal(scatter[..., 3:, 3:], axis1=-2, axis2=-1)
        theta_squares = (w_squares @ np.outer(axis, axis).reshape(9))[..., None]  # theta's error is u . w
        theta_mean = (mean[..., :3] @ axis)[..., None]
        # Every origin at once: at o, a moves by -R o, so the translation error is g - b x w with b = R o.
        squares = np.concatenate(
            [
                g_squares[..., None, :]
                - 2 * (wg @ E).reshape(count, sets, len(at), 3)
                + (w_squares @ F).reshape(count, sets, len(at), 3),
                np.broadcast_to(theta_squares[..., None, :], (count, sets, len(at), 1)),
            ],
            axis=-1,
        )
        means = np.concatenate(
            [
                mean[..., None, 3:] - (mean[..., :3] @ B).reshape(count, sets, len(at), 3),
                np.broadcast_to(theta_mean[..., None, :], (count, sets, len(at), 1)),
            ],
            axis=-1,
        )
        values = aggregates(np.moveaxis(squares, 2, 1), np.moveaxis(means, 2, 1), draws)  # (count, origins, 4)
        for aggregation, value in values.items():
            for i, origin in enumerate(at):
                parts.setdefault((aggregation, origin), []).append(value[:, i])
    degrees = np.array([1.0, 1.0, 1.0, np.degrees(1.0)])  # theta in degrees, as in Table 3
    return {reading: np.concatenate(value) * degrees for reading, value in parts.items()}


def exact_aggregates(experiment: Experiment, n: int, sampling: str) -> dict[tuple[str, str], np.ndarray]:
    """{(aggregation, origin): (exact replications, 4)} from replications with real estimates at N = n."""
    settings = experiment.settings
    study, trials = settings.readings, settings.trials
    vertices = scenes.model_of(settings.scene).vertices
    T_true = scenes.true_motion(settings.motion)
    rng = scenes.rng_for(experiment, EXACT_STREAM, SAMPLINGS.index(sampling), n)
    count = study.exact_replications
    chosen = draw_sets(rng, vertices, n, count * trials.point_sets, sampling).reshape(count, trials.point_sets, n, 3)
    measured = scenes.measure_points(rng, T_true, chosen, settings.noise.sigma, trials.noise_draws)
    T = estimators.get(study.estimator).estimate(chosen[:, :, None], measured)
    theta = estimated_parameters(T)[..., 3:]
    out = {}
    for origin, at in origins(vertices).items():
        parameters = np.concatenate([T[..., :3, 3] + T[..., :3, :3] @ at, theta], axis=-1)  # t' = t + R o
        mean = parameters.mean(axis=-2)
        squares = ((parameters - mean[..., None, :]) ** 2).sum(axis=-2)
        for aggregation, value in aggregates(squares, mean, trials.noise_draws).items():
            out[(aggregation, origin)] = value
    return out


def _motion(experiment: Experiment) -> tuple[np.ndarray, np.ndarray]:
    axis = np.asarray(experiment.settings.motion.axis, dtype=float)
    return scenes.true_motion(experiment.settings.motion)[:3, :3], axis / np.linalg.norm(axis)


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    (which,) = key
    if which == "limits":
        return {"cells": [], "columns": [], "limits": limit_rows(experiment), "check": []}
    sampling = which
    paper = paper_values.table3().set_index(["method", "n_points"])
    sizes = [n for n in experiment.settings.sizes if ("DQ", n) in paper.index]
    model = {n: first_order_aggregates(experiment, n, sampling) for n in sizes}
    exact = {n: exact_aggregates(experiment, n, sampling) for n in sizes}
    cell_rows, column_rows, check_rows = [], [], []
    for aggregation in AGGREGATIONS:
        for origin in ORIGINS:
            reading = {"aggregation": aggregation, "origin": origin, "sampling": sampling}
            values = {n: model[n][(aggregation, origin)] for n in sizes}
            for method in METHODS:
                rows = [
                    reading
                    | {"N": n, "parameter": p, "method": method}
                    | cell_statistics(values[n][:, i], float(paper.loc[(method, n), f"sd_{p}"]))
                    for n in sizes
                    for i, p in enumerate(PARAMETERS)
                ]
                cell_rows += rows
                column_rows.append(reading | {"method": method} | column_statistics(rows, values, experiment))
            check_rows += [
                reading
                | {"N": n, "parameter": p}
                | check_statistics(exact[n][(aggregation, origin)][:, i], values[n][:, i])
                for n in sizes
                for i, p in enumerate(PARAMETERS)
            ]
    return {"cells": cell_rows, "columns": column_rows, "limits": [], "check": check_rows}


def cell_statistics(values: np.ndarray, published_value: float) -> dict:
    """One published value among one cell's replicated aggregates: the central 95% range (with the Monte Carlo
    standard error of its ends, relative), the median and the two-sided p-value."""
    ordered = np.sort(values)
    low, median, high = np.quantile(ordered, [ALPHA / 2, 0.5, 1 - ALPHA / 2])
    return {
        "published": published_value,
        "median": float(median),
        "low": float(low),
        "high": float(high),
        "range_relative_se": max(_quantile_relative_se(ordered, q) for q in (ALPHA / 2, 1 - ALPHA / 2)),
        "p_value": p_value(values, published_value),
        "reproduced": bool(low <= published_value <= high),
    }


def _quantile_relative_se(ordered: np.ndarray, q: float) -> float:
    """A sample quantile's standard error from the order statistics one binomial sd of rank on either side."""
    count = len(ordered)
    rank, spread = q * (count - 1), np.sqrt(count * q * (1 - q))
    below, above = ordered[max(0, int(rank - spread))], ordered[min(count - 1, int(np.ceil(rank + spread)))]
    return float((above - below) / 2 / np.quantile(ordered, q))


def p_value(values: np.ndarray, observed: float) -> float:
    """Two-sided Monte Carlo p-value of `observed` among `values` (the +1 counts the observation itself)."""
    below, above = int((values <= observed).sum()), int((values >= observed).sum())
    return min(1.0, 2 * (min(below, above) + 1) / (len(values) + 1))


def column_statistics(rows: list[dict], values: dict[int, np.ndarray], experiment: Experiment) -> dict:
    """A published column against the replications as a whole: its distance (the root mean square over its cells
    of the distance from the cell's mean, in sds of the log-aggregate) against every replication's, theta's fall
    from N = 10 to 30, and the noise sigma at which the column fits best, with the sigmas at which it fits at all.

    Every aggregate is proportional to sigma (the first-order model is linear in the noise), so another sigma shifts
    each observed log by the same amount and the distance is a quadratic in that shift: the sigmas whose column p
    is at least ALPHA are the roots' interval, exactly."""
    logs = np.log(np.array([values[r["N"]][:, PARAMETERS.index(r["parameter"])] for r in rows]))
    observed = np.log([r["published"] for r in rows])
    mean, sd = logs.mean(axis=1), logs.std(axis=1, ddof=1)
    replicated = np.sqrt((((logs - mean[:, None]) / sd[:, None]) ** 2).mean(axis=0))
    offset = observed - mean
    distance = float(np.sqrt(((offset / sd) ** 2).mean()))
    out = {
        "cells": len(rows),
        "reproduced_cells": sum(r["reproduced"] for r in rows),
        "column_distance": distance,
        "column_p": float(((replicated >= distance).sum() + 1) / (len(replicated) + 1)),
    }
    out |= _theta_ratio(rows, values)
    # Distance^2 at shift s is mean(((offset - s) / sd)^2) = a s^2 - 2 b s + c; the column p is at least ALPHA while
    # the distance is at most the replicated distances' value that ALPHA (R + 1) - 1 of them reach.
    a, b, c = (1 / sd**2).mean(), (offset / sd**2).mean(), (offset**2 / sd**2).mean()
    best = b / a
    reached = np.sort(replicated)[::-1][max(0, int(np.ceil(ALPHA * (len(replicated) + 1) - 1)) - 1)]
    discriminant = b * b - a * (c - reached**2)
    sigma = experiment.settings.noise.sigma
    half = np.sqrt(discriminant) / a if discriminant >= 0 else np.nan
    best_distance = np.sqrt(max(c - b * b / a, 0.0))
    return out | {
        "sigma_best": float(sigma * np.exp(best)),
        "sigma_low": float(sigma * np.exp(best - half)),
        "sigma_high": float(sigma * np.exp(best + half)),
        "sigma_best_p": float(((replicated >= best_distance).sum() + 1) / (len(replicated) + 1)),
    }


def _theta_ratio(rows: list[dict], values: dict[int, np.ndarray]) -> dict:
    published = {r["N"]: r["published"] for r in rows if r["parameter"] == "theta_deg"}
    return {f"theta_ratio_{what}": v for what, v in theta_fall(values, published).items()}


def check_statistics(exact: np.ndarray, model: np.ndarray) -> dict:
    """The full Monte Carlo replications of one cell against its first-order ones."""
    low, high = np.quantile(model, [ALPHA / 2, 1 - ALPHA / 2])
    return {
        "exact_median": float(np.median(exact)),
        "model_median": float(np.median(model)),
        "median_ratio": float(np.median(exact) / np.median(model)),
        "exact_in_range": float(((exact >= low) & (exact <= high)).mean()),
        "ks_p": float(stats.ks_2samp(exact, model, method="asymp").pvalue),  # exact p costs 100x, for no gain here
    }


def limit_rows(experiment: Experiment) -> list[dict]:
    """Per distinct published value (SVD and DQ share their theta values) and aggregation: the probability that
    the aggregate falls to it even with every point set at the protocol's limit (any geometry, origin and
    sampling), raw and Holm-adjusted over the distinct values."""
    settings = experiment.settings
    sets, draws = settings.trials.point_sets, settings.trials.noise_draws
    table = paper_values.table3()
    distinct: dict[tuple[int, str, float], list[str]] = {}
    for row in table.itertuples():
        if row.n_points in settings.sizes:
            for p in PARAMETERS:
                distinct.setdefault((row.n_points, p, float(getattr(row, f"sd_{p}"))), []).append(row.method)
    limits = {n: protocol_limits(settings, n) for n, _, _ in distinct}
    rows = []
    for aggregation in AGGREGATIONS:
        part = []
        for (n, p, value), methods in distinct.items():
            limit = limits[n][p]
            part.append(
                {
                    "aggregation": aggregation,
                    "methods": " and ".join(methods),
                    "N": n,
                    "parameter": p,
                    "published": value,
                    "limit": limit,
                    "probability_at_most": probability_at_most(aggregation, value / limit, sets, draws),
                }
            )
        rows += with_holm(part)
    return rows


def probability_at_most(aggregation: str, ratio: float, sets: int, draws: int) -> float:
    """P(aggregate <= ratio x limit) when every point set's estimates have the limit's sd: exact laws of sample
    sds of Gaussian draws (chi for a set's, chi^2 sums for the root mean square and the pooled, a binomial count of
    sets below for the median, the discretised convolution for the mean)."""
    one_set = stats.chi2.cdf((draws - 1) * ratio**2, draws - 1)
    if aggregation == "mean_sd_ddof1":
        return probability_mean_sd_at_most(ratio, 1.0, sets, draws, 1)
    if aggregation == "mean_sd_ddof0":
        return probability_mean_sd_at_most(ratio, 1.0, sets, draws, 0)
    if aggregation == "median_sd":
        return float(stats.binom.sf(sets // 2, sets, one_set))  # at least (sets + 1) / 2 sets at or below
    if aggregation == "single_set":
        return float(one_set)
    if aggregation == "pooled":  # every draw of every set iid at the limit: one sample sd of sets x draws values
        return float(stats.chi2.cdf((sets * draws - 1) * ratio**2, sets * draws - 1))
    return float(stats.chi2.cdf(sets * (draws - 1) * ratio**2, sets * (draws - 1)))  # rms_sd
