"""Running a geometry-sensitivity experiment: the variants of the stand-in, and the first-order distribution of
the Table 3 aggregate for each."""

from itertools import permutations, product

import numpy as np

from ... import paper_values, scenes
from ...experiment import Experiment
from ...table3.draws import distinct_vertex_sets
from ...table3.features import SCALING_SIZES, theta_fall
from ...table3.origins import box_origins
from ...table3.prediction import predicted_set_sd
from ...table3.protocol import PARAMETERS
from ...table3.statistics import CONFIDENCE

SHAPE_STREAM, SIMULATION_STREAM = 3, 4  # generators (seed, 3, group, i) and (seed, 4, cell, N)


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """(group, index) of every variant, the stand-in first."""
    study = experiment.settings.sensitivity
    keys = [("stand-in", 0)]
    keys += [("origin", i) for i in range(len(_origins(_stand_in(experiment))))]
    keys += [("sides", i) for i in range(len(_side_orders()))]
    keys += [("random", i) for i in range(study.random_shapes)]
    keys += [("surface", i) for i in range(study.surface_shapes)]
    return [*keys, ("edges", 0)]


def _stand_in(experiment: Experiment) -> np.ndarray:
    return scenes.model_of(experiment.settings.scene).vertices


def _origins(vertices: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Other model origins than the stand-in's corner (0, 0, 0): the box's other corners, the box centre and the
    vertices' centroid."""
    at = box_origins(vertices)
    corners = [c for name, c in at.items() if name.startswith("corner_")]
    out = [(f"origin at corner ({', '.join(f'{v:g}' for v in c)})", c) for c in corners]
    return [*out, ("origin at the box centre", at["box_centre"]), ("origin at the centroid", at["centroid"])]


def _side_orders() -> list[tuple[int, int, int]]:
    return [order for order in permutations(range(3)) if order != (0, 1, 2)]


def variant(experiment: Experiment, key: tuple) -> tuple[str, np.ndarray]:
    """(name, vertices) of one variant, all in the stand-in's box with its lowest corner at the origin unless the
    variant is about the origin."""
    group, index = key
    vertices = _stand_in(experiment)
    extents = np.ptp(vertices, axis=0)
    if group == "stand-in":
        return "the stand-in, origin at a corner (as in table3)", vertices
    if group == "origin":
        name, origin = _origins(vertices)[index]
        return name, vertices - origin
    if group == "sides":
        order = _side_orders()[index]
        return f"sides {' x '.join(f'{extents[i]:g}' for i in order)} along x, y, z", vertices[:, order]
    if group == "edges":
        return "32 points evenly along the box's 12 edges", _edge_points(extents, len(vertices))
    rng = scenes.rng_for(experiment, SHAPE_STREAM, {"random": 0, "surface": 1}[group], index)
    if group == "random":
        return f"32 points uniform in the box, #{index + 1}", rng.uniform(0, extents, (len(vertices), 3))
    return f"32 points uniform on the box's faces, #{index + 1}", _surface_points(rng, extents, len(vertices))


def _surface_points(rng: np.random.Generator, extents: np.ndarray, count: int) -> np.ndarray:
    """Uniform on the surface: a face chosen by area, then a uniform point on it."""
    areas = np.array([extents[1] * extents[2], extents[0] * extents[2], extents[0] * extents[1]])
    axis = rng.choice(3, size=count, p=areas / areas.sum())
    points = rng.uniform(0, extents, (count, 3))
    points[np.arange(count), axis] = extents[axis] * rng.integers(0, 2, count)
    return points


def _edge_points(extents: np.ndarray, count: int) -> np.ndarray:
    """`count` points at equal steps along the 12 edges (the corners included), walked edge by edge."""
    corners = np.array(list(product([0, 1], repeat=3)), dtype=float) * extents
    edges = [(a, b) for a, b in permutations(range(8), 2) if a < b and (corners[a] != corners[b]).sum() == 1]
    lengths = np.array([np.linalg.norm(corners[b] - corners[a]) for a, b in edges])
    at = (np.arange(count) + 0.5) * lengths.sum() / count
    edge = np.searchsorted(np.cumsum(lengths), at)
    offset = (at - np.concatenate([[0], np.cumsum(lengths)])[edge]) / lengths[edge]
    starts, ends = np.array([corners[a] for a, _ in edges]), np.array([corners[b] for _, b in edges])
    return starts[edge] + offset[:, None] * (ends[edge] - starts[edge])


def simulated_aggregates(experiment: Experiment, vertices: np.ndarray, n: int, rng: np.random.Generator):
    """(replications, 4): the mean-of-set-sd aggregate of simulated protocol runs on these vertices: random sets
    of n distinct vertices, each set's first-order sd, times sqrt(chi2(draws - 1) / (draws - ddof))."""
    settings = experiment.settings
    sets, draws = settings.trials.point_sets, settings.trials.noise_draws
    replications = settings.sensitivity.replications
    chosen = distinct_vertex_sets(rng, vertices, n, replications * sets)
    T_true = scenes.true_motion(settings.motion)
    sd = predicted_set_sd(chosen, T_true, settings.noise.sigma).reshape(replications, sets, 4)
    spread = np.sqrt(rng.chisquare(draws - 1, sd.shape) / (draws - settings.aggregation.ddof))
    return (sd * spread).mean(axis=1)


def ordered_alike(values: np.ndarray, reference: np.ndarray) -> bool:
    """Whether x, y, z are ordered as in the reference (a tie there allows either order)."""
    return all(
        (values[i] < values[j]) == (reference[i] < reference[j])
        for i in range(3)
        for j in range(3)
        if reference[i] != reference[j]
    )


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    settings = experiment.settings
    group, _index = key
    name, vertices = variant(experiment, key)
    paper = paper_values.table3()
    column = paper[paper.method == settings.sensitivity.published_method].set_index("n_points")
    sizes = [n for n in settings.sizes if n in column.index]
    cell_index = cells(experiment, names).index(key)
    alpha = 1 - CONFIDENCE
    levels, aggregates, orderings = [], {}, 0
    for n in sizes:
        values = simulated_aggregates(
            experiment, vertices, n, scenes.rng_for(experiment, SIMULATION_STREAM, cell_index, n)
        )
        aggregates[n] = values
        low, high = np.quantile(values, alpha / 2, axis=0), np.quantile(values, 1 - alpha / 2, axis=0)
        reference = column.loc[n, [f"sd_{p}" for p in PARAMETERS]].to_numpy(dtype=float)
        for i, p in enumerate(PARAMETERS):
            levels.append(
                {
                    "group": group,
                    "variant": name,
                    "n_points": n,
                    "parameter": p,
                    "expected": float(values[:, i].mean()),
                    "low": float(low[i]),
                    "high": float(high[i]),
                    "published": float(reference[i]),
                    "consistent": bool(low[i] <= reference[i] <= high[i]),
                }
            )
        orderings += ordered_alike(values[:, :3].mean(axis=0), reference[:3])
    feature = {
        "group": group,
        "variant": name,
        "levels_reproduced": sum(r["consistent"] for r in levels),
        "cells": len(levels),
        "orderings_reproduced": orderings,
        "sizes": len(sizes),
    }
    feature |= _scaling(aggregates, column)
    return {"levels": levels, "features": [feature]}


def _scaling(aggregates: dict[int, np.ndarray], column) -> dict:
    """theta's fall (`theta_fall`), with the ratio of the expected aggregates beside its range."""
    fall = theta_fall(aggregates, dict(column["sd_theta_deg"]))
    small, large = SCALING_SIZES
    theta = PARAMETERS.index("theta_deg")
    present = {small, large} <= set(aggregates)
    ratio = aggregates[small][:, theta].mean() / aggregates[large][:, theta].mean() if present else np.nan
    return {
        "theta_ratio": float(ratio),
        "theta_ratio_low": fall["low"],
        "theta_ratio_high": fall["high"],
        "published_theta_ratio": fall["published"],
        "scaling_reproduced": fall["reproduced"],
    }
