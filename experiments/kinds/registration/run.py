"""Registration experiments: every estimator inside every ICP front-end, on real pairs and a synthetic one.

A run that raises (no pairs within the gate, a degenerate estimate) is recorded as a failed row with the
error's name; wall times are kept in their own column, which the configs diff loosely.
"""

import time

import numpy as np

from rigidbench.estimators import EstimatorError
from rigidbench.estimators.geometry import apply, homogeneous, pose_errors, rotation_about

from ... import datasets, frontends, scenes
from ...datasets import ScanPair
from ...experiment import Experiment
from ...frontends.kiss import kiss_icp_own
from . import VARIANTS


def synthetic_pair(experiment: Experiment) -> ScanPair:
    """Two partial views of the Feeder's surface with known motion: each keeps the samples whose outward normal
    faces its viewpoint (no occlusion test); the target is moved by the config's motion and gets its noise."""
    rng = scenes.rng_for(experiment, 0)
    model = scenes.feeder()
    count = experiment.settings.registration.synthetic_points
    centre = model.vertices.mean(axis=0)
    views = []
    for viewpoint in (np.array([1.0, -1.5, 1.2]), np.array([-0.6, -1.5, 1.4])):
        points, normals = model.sample_surface(rng, 3 * count)
        facing = np.einsum("ij,ij->i", normals, viewpoint[None] * 1000 + centre - points) > 0
        views.append(points[facing][:count])
    T = scenes.true_motion(experiment.settings.motion)
    target = apply(T, views[1]) + experiment.settings.noise.sigma * rng.standard_normal(views[1].shape)
    return ScanPair("feeder-views", views[0], target, T)


def load_pairs(experiment: Experiment, data_dir) -> list[ScanPair]:
    study, root = experiment.settings.registration, datasets.data_dir(data_dir)
    if study.dataset == "synthetic":
        return [synthetic_pair(experiment)]
    if study.dataset == "stanford-bunny":
        return [datasets.bunny_pair(root, *pair.split("<-")) for pair in study.pairs]
    return [{"small-gicp": datasets.lidar_pair, "3dmatch-demo": datasets.threedmatch_pair}[study.dataset](root)]


def perturbed_start(experiment: Experiment, pair: ScanPair, index: int) -> np.ndarray:
    """The ground truth moved by `perturbation_deg` about a random axis through the source centroid and by
    `perturbation` in a random direction (seeded per pair), or the identity."""
    study = experiment.settings.registration
    if study.start == "identity":
        return np.eye(4)
    rng = scenes.rng_for(experiment, 1, index)
    R = rotation_about(rng.standard_normal(3), np.radians(study.perturbation_deg))
    direction = rng.standard_normal(3)
    centroid = pair.source.mean(axis=0)
    shift = homogeneous(R, centroid - R @ centroid + study.perturbation * direction / np.linalg.norm(direction))
    return pair.T_target_source @ shift


def _frontend_options(study, variant: str, seed: int) -> tuple[str, dict]:
    chosen = VARIANTS[variant]
    options = {"seed": seed} if chosen.seeded else {}
    if study.voxel:
        options["voxel"] = study.voxel
    if study.gate and chosen.gated:
        options["gate"] = study.gate
    options.update(chosen.options)
    if chosen.global_start and study.feature_voxel:
        options["feature_voxel"] = study.feature_voxel
    return chosen.frontend, options


def _errors(T: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    rotation, translation = pose_errors(T, truth)
    return float(rotation), float(translation)


_PAIRS: dict[tuple, list[ScanPair]] = {}


def _pairs(experiment: Experiment, data_dir) -> list[ScanPair]:
    """The experiment's scan pairs, read once per process for all its cells."""
    key = (experiment.digest, str(datasets.data_dir(data_dir)))
    if key not in _PAIRS:
        _PAIRS.clear()
        _PAIRS[key] = load_pairs(experiment, data_dir)
    return _PAIRS[key]


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per pair, front-end and estimator, then one per own registration (kiss-icp's) and pair: the listed
    front-ends only."""
    study = experiment.settings.registration
    count = len(study.pairs) if study.dataset == "stanford-bunny" else 1
    inside = [v for v in study.frontends if not VARIANTS[v].own_registration]
    own = [v for v in study.frontends if VARIANTS[v].own_registration]
    keys = [(i, variant, name) for i in range(count) for variant in inside for name in names]
    return keys + [(i, variant, VARIANTS[variant].own_registration) for variant in own for i in range(count)]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    i, variant, name = key
    study = experiment.settings.registration
    pairs = _pairs(experiment, data_dir)
    history_pair = study.history_pair or pairs[0].name
    rows, history = [], []
    pair = pairs[i]
    start = perturbed_start(experiment, pair, i)
    row = {"pair": pair.name, "frontend": VARIANTS[variant].row_frontend(variant), "estimator": name}
    began = time.perf_counter()
    try:
        if VARIANTS[variant].own_registration:  # kiss-icp's, the one peer that registers on its own
            options = {"voxel": study.voxel} if study.voxel else {}
            T, result = kiss_icp_own(pair.source, pair.target, start, **options), None
        else:
            frontend, options = _frontend_options(study, variant, experiment.seed)
            result = frontends.align(
                pair.source,
                pair.target,
                estimator=name,
                frontend=frontend,
                init=None if VARIANTS[variant].global_start else start,
                max_iterations=study.max_iterations,
                tolerance=study.tolerance,
                **options,
            )
            T = result.transform
    except (ValueError, ArithmeticError, EstimatorError) as error:
        failure = f"{error}" if isinstance(error, EstimatorError) else ""  # an estimator's own failure, named
        rows.append(
            row
            | {
                "status": type(error).__name__,
                "converged": False,
                "iterations": 0,
                "rotation_error_deg": np.nan,
                "translation_error": np.nan,
                "success": False,
                "ignored": "",
                "failures": failure,
                "wall_s": time.perf_counter() - began,
            }
        )
        return {"runs": rows, "history": history}
    rotation, translation = _errors(T, pair.T_target_source)
    rows.append(
        row
        | {
            "status": "ok",
            "converged": result.converged if result else True,
            "iterations": result.iterations if result else 0,
            "rotation_error_deg": rotation,
            "translation_error": translation,
            "success": bool(rotation < study.success_rotation_deg and translation < study.success_translation),
            "ignored": " ".join(result.ignored) if result else "",
            "failures": "",
            "wall_s": time.perf_counter() - began,
        }
    )
    if result and pair.name == history_pair:
        for k, step in enumerate([None, *result.history]):
            pose = result.initial if step is None else step.pose
            rotation, translation = _errors(pose, pair.T_target_source)
            history.append(
                row
                | {
                    "iteration": k,
                    "pairs": 0 if step is None else step.pairs,
                    "rotation_error_deg": rotation,
                    "translation_error": translation,
                }
            )
    return {"runs": rows, "history": history}
