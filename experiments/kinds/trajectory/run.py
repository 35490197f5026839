"""Trajectory alignment: each shared estimate aligned to its ground truth by every estimator, in each mode that
applies, measured by the APE of its positions; and evo 1.38.1's own APE of the same pair and mode, computed here.

A cell is (pair, mode, estimator): the pair read and paired pose by pose (`trajectories.files.paired`: evo's
association by nearest timestamp, or frame by frame for KITTI), the estimate aligned in the mode with the
estimator as the aligner (`trajectories.alignment.align`), and the APE of the translation part with evo's
statistics (`trajectories.ape_rpe.ape`). `none` and `origin` fit nothing, so they are one cell each, whatever the
estimators. The aligner's own time is the estimator's call alone on the paired positions, the median of
`repeats` calls; reading, pairing and the APE are not timed. evo's rmse is computed live from the same files by
evo's own readers, `sync.associate_trajectories`, `PosePath3D.align`/`align_origin` and `metrics.APE`
(evo/core/metrics.py:409), so the report can say to how many digits every aligner reproduces it.
"""

import functools
import math
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from rigidbench import estimators

from ... import datasets
from ...datasets import MissingDataError
from ...experiment import Experiment
from ...trajectories import ape_rpe, files
from ...trajectories.alignment import align
from ...trajectories.io import Trajectory
from . import FITTED, NO_FIT, Pair

FIGURE_ESTIMATOR = "dq"
"""The aligner whose result the figure draws (else the first estimator the experiment runs)."""


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per pair, mode and estimator; one per pair and mode for the modes that fit nothing."""
    keys = []
    for pair in experiment.settings.trajectories.pairs:
        for mode in pair.modes:
            keys += [(pair.name, mode, name) for name in names] if mode in FITTED else [(pair.name, mode, NO_FIT)]
    return keys


def figure_estimator(names: list[str]) -> str:
    return FIGURE_ESTIMATOR if FIGURE_ESTIMATOR in names else names[0]


def _paths(pair: Pair, data_dir: Path | str | None) -> tuple[Path, Path, Path | None]:
    """The pair's files in the data folder; a missing one skips the experiment (MissingDataError)."""
    folder = datasets.TRAJECTORIES.require(datasets.data_dir(data_dir))
    named = [pair.reference, pair.estimate, *([pair.times] if pair.times else [])]
    if missing := [name for name in named if not (folder / name).is_file()]:
        raise MissingDataError(f"pair {pair.name!r} names {', '.join(missing)}, which {folder} does not hold")
    return folder / pair.reference, folder / pair.estimate, folder / pair.times if pair.times else None


def _paired(experiment: Experiment, pair: Pair, data_dir) -> tuple[Trajectory, Trajectory]:
    """The pair read and paired pose by pose (once per process for all its cells: `_read_pair`)."""
    return _read_pair(*_paths(pair, data_dir), pair.format, experiment.settings.trajectories.max_diff)


@functools.lru_cache(maxsize=1)  # the cells of a pair run one after another
def _read_pair(
    reference: Path, estimate: Path, times: Path | None, format: str, max_diff: float
) -> tuple[Trajectory, Trajectory]:
    return files.paired(reference, estimate, format, times, max_diff)


def evo_rmse(experiment: Experiment, pair: Pair, mode: str, data_dir) -> float:
    """evo 1.38.1's APE rmse of the translation part for the pair in `mode`, as `evo_ape` computes it (with
    `--align`, `--correct_scale`, `--align_origin` as the mode asks); NaN when evo does not import. Once per
    pair and mode in a process."""
    return _evo_rmse(*_paths(pair, data_dir), pair.format, experiment.settings.trajectories.max_diff, mode)


@functools.lru_cache(maxsize=1)  # the cells of a pair and mode run one after another
def _evo_rmse(reference_path: Path, estimate_path: Path, times: Path | None, format: str, max_diff: float, mode: str):
    try:  # evo is in the locked environment, but it is a peer's package: its absence leaves the column empty
        from evo.core import metrics, sync
        from evo.core.trajectory import PoseTrajectory3D
        from evo.tools import file_interface
    except ImportError:
        return float("nan")
    if format == "kitti":
        reference, estimate = (file_interface.read_kitti_poses_file(p) for p in (reference_path, estimate_path))
        if times is not None:  # evo's KITTI reader has no times: the timed trajectories are built from its poses
            stamps = np.loadtxt(times, ndmin=1)
            reference, estimate = (
                PoseTrajectory3D(poses_se3=t.poses_se3, timestamps=stamps) for t in (reference, estimate)
            )
    else:
        reference, estimate = (file_interface.read_tum_trajectory_file(p) for p in (reference_path, estimate_path))
    if isinstance(reference, PoseTrajectory3D):
        reference, estimate = sync.associate_trajectories(reference, estimate, max_diff=max_diff)
    if mode == "origin":
        estimate.align_origin(reference)
    elif mode != "none":
        estimate.align(reference, correct_scale=mode == "sim3", correct_only_scale=mode == "scale")
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((reference, estimate))
    return float(ape.get_statistic(metrics.StatisticsType.rmse))


def aligner_seconds(name: str, model: np.ndarray, measured: np.ndarray, repeats: int) -> float:
    """The median time of the estimator's own call on the paired positions (estimate's as the model points,
    reference's as the measured ones, as `align` calls it)."""
    estimator, seconds = estimators.get(name), []
    for _ in range(repeats):
        began = time.perf_counter()
        estimator.estimate(model, measured)
        seconds.append(time.perf_counter() - began)
    return statistics.median(seconds)


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    name, mode, estimator = key
    study = experiment.settings.trajectories
    pair = next(p for p in study.pairs if p.name == name)
    reference, estimate = _paired(experiment, pair, data_dir)
    fitted = estimator != NO_FIT
    aligned, alignment = align(reference, estimate, mode, estimator) if fitted else align(reference, estimate, mode)
    row = {"pair": name, "mode": mode, "estimator": estimator, "poses": len(reference)}
    row |= ape_rpe.ape(reference, aligned, alignment).statistics
    row |= {
        "scale": alignment.scale,
        "rotation_deg": float(np.degrees(Rotation.from_matrix(alignment.rotation).magnitude())),
        "translation_norm": float(np.linalg.norm(alignment.translation)),
        "evo_rmse": evo_rmse(experiment, pair, mode, data_dir),
        "align_s": (
            aligner_seconds(estimator, estimate.positions, reference.positions, study.repeats) if fitted else np.nan
        ),
    }
    paths = []
    if mode == pair.shown_mode and estimator in (NO_FIT, figure_estimator(names)):
        shown = np.arange(0, len(reference), math.ceil(len(reference) / study.figure_points))
        for which, trajectory in (("reference", reference), ("estimate", aligned)):
            paths += [
                {"pair": name, "mode": mode, "estimator": estimator, "trajectory": which, "pose": int(i)}
                | dict(zip("xyz", map(float, trajectory.positions[i]), strict=True))
                for i in shown
            ]
    return {"ape": [row], "paths": paths}
