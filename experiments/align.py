"""`rigidbench align SOURCE TARGET`: register two scan files with one estimator inside one ICP front-end, and say how
far the result is from a ground truth when one is given.

from rigidbench.experiments.align import align
result = align("bun045.ply", "bun000.ply", truth="bunny:bun000:bun045")
result.transform, result.fitness, result.rotation_error_deg, result.translation_error
"""

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from rigidbench import estimators
from rigidbench.estimators.geometry import apply, nearest_rigid, pose_errors

from . import datasets, frontends
from .frontends.base import check_pose, positive_option, spacing
from .frontends.kiss import kiss_icp_own
from .kinds.registration import VARIANTS, Variant
from .scans import read_scan

DEFAULT_FRONTEND = "kdtree"
"""On bun000 <- bun045 from the identity (34 degrees off) kdtree and open3d reach the same pose, 0.13 degrees and
0.16 mm from bun.conf's truth (within its stated accuracy); kdtree needs no extra. kiss-icp stalls 26 degrees off."""

WRITTEN_DIGITS_TOLERANCE = 1e-3
"""How far from the identity R^T R of a 4x4 read from a text file may be before it is refused rather than projected
onto the nearest rotation. A matrix written with 4 significant digits is off by up to 5e-5 per entry, so R^T R by
about 3e-4 (small_gicp's T_target_source.txt: 9e-7); a scale of 1.001 or a shear is off by more."""

INLIER_SPACINGS = 2
"""The default inlier distance in target point spacings (median nearest-neighbour distance): as kdtree's smallest
gate, the distance within which a well-aligned point of an overlapping surface finds a partner."""


class AlignError(ValueError):
    """What `align` cannot work from: a missing scan file, a bad front-end name, truth or init; the message says
    what it found and what it accepts."""


@dataclass(frozen=True)
class DatasetPair:
    """A truth spec's dataset: how to load its pairs, and the scan names of its one pair when it has only one."""

    load: Callable[..., datasets.ScanPair]  # (root, target, source), the names optional for a one-pair dataset
    scans: str  # the names it knows, for messages


def _single(loader, name: str, target: str, source: str) -> DatasetPair:
    def load(root: Path, target_name: str | None = None, source_name: str | None = None) -> datasets.ScanPair:
        if (target_name, source_name) not in ((None, None), (target, source)):
            raise AlignError(
                f"truth {name}:{target_name}:{source_name}: {name} has one pair, {name}:{target}:{source} "
                f"(target:source), also written {name}"
            )
        return loader(root)

    return DatasetPair(load, f"{target}:{source}")


def _bunny(root: Path, target: str | None = None, source: str | None = None) -> datasets.ScanPair:
    if target is None:
        raise AlignError("a bunny truth names its scans, bunny:TARGET:SOURCE, such as bunny:bun000:bun045")
    return datasets.bunny_pair(root, target, source)


TRUTH_DATASETS = {
    "bunny": DatasetPair(_bunny, "TARGET:SOURCE from bun.conf, such as bun000:bun045"),
    "small_gicp": _single(datasets.lidar_pair, "small_gicp", "target", "source"),
    "3dmatch": _single(datasets.threedmatch_pair, "3dmatch", "ref", "src"),
}
"""The datasets a truth spec may name (`dataset:target:source`; the one-pair datasets also by name alone)."""


@dataclass(frozen=True, eq=False)
class Alignment:
    """The pose of SOURCE in TARGET's frame and how well it fits; with a truth, how far it is from it."""

    transform: np.ndarray  # T_target_source, 4x4: maps source points into the target's frame
    iterations: int | None  # ICP iterations run (None: kiss-icp's own registration does not report them)
    converged: bool | None  # whether the pose stopped changing before the iteration limit (None: not reported)
    fitness: float  # fraction of source points with a target point within inlier_distance at `transform`
    inlier_rmse: float  # RMS distance of those pairs (data's units); NaN when there are none
    inlier_distance: float
    estimator: str
    frontend: str
    source_points: int
    target_points: int
    ignored: tuple[str, ...] = ()  # what the front-end supplied that the estimator cannot use
    notes: tuple[str, ...] = ()  # what was done to the input or may make the errors meaningless
    truth: np.ndarray | None = field(default=None, repr=False)
    truth_from: str = ""  # the file or dataset pair the truth came from
    rotation_error_deg: float | None = None  # angle of R R_truth^T, degrees
    translation_error: float | None = None  # |t - t_truth|, data's units

    def as_json(self) -> dict:
        """One JSON-ready object: the transform as nested lists, NaN as None."""
        out = {
            "transform": self.transform.tolist(),
            "iterations": self.iterations,
            "converged": self.converged,
            "fitness": self.fitness,
            "inlier_rmse": None if math.isnan(self.inlier_rmse) else self.inlier_rmse,
            "inlier_distance": self.inlier_distance,
            "estimator": self.estimator,
            "frontend": self.frontend,
            "source_points": self.source_points,
            "target_points": self.target_points,
            "ignored": list(self.ignored),
            "notes": list(self.notes),
        }
        if self.truth is not None:
            out |= {
                "truth": self.truth_from,
                "truth_transform": self.truth.tolist(),
                "rotation_error_deg": self.rotation_error_deg,
                "translation_error": self.translation_error,
            }
        return out

    def summary(self) -> str:
        """The result for people: the transform, then each number with what it means."""
        rows = [f"T_target_source (maps source points into the target's frame), {self.frontend} with {self.estimator}:"]
        rows += ["  " + " ".join(f"{value:15.9f}" for value in row) for row in self.transform]
        state = {True: "converged", False: "not converged: the pose still moved at the last one"}.get(
            self.converged, "not reported by kiss-icp's own registration"
        )
        rows += [
            f"iterations          {'-' if self.iterations is None else self.iterations} ({state})",
            f"fitness             {self.fitness:.4f}  fraction of the {self.source_points} source points with a target "
            f"point within {self.inlier_distance:.3g}",
            f"inlier_rmse         {self.inlier_rmse:.4g}  RMS distance of those pairs, in the data's units",
        ]
        if self.truth is not None:
            rows += [
                f"truth               {self.truth_from}",
                f"rotation_error_deg  {self.rotation_error_deg:.4g}  angle between the rotation and the truth's, "
                f"in degrees",
                f"translation_error   {self.translation_error:.4g}  distance between the translation and the "
                f"truth's, in the data's units",
            ]
        rows += (
            [f"ignored             {', '.join(self.ignored)}: the estimator cannot use them"] if self.ignored else []
        )
        return "\n".join(rows + [f"note: {note}" for note in self.notes])


def _scan(path: Path | str, role: str) -> tuple[np.ndarray, int]:
    """The points of a scan file without its (0, 0, 0) no-return markers, and how many were dropped."""
    try:
        points = read_scan(path)
    except FileNotFoundError as error:
        raise AlignError(f"{role}: {error}") from None
    returns = np.any(points != 0, axis=1)
    return points[returns], int(len(points) - returns.sum())


def read_transform(path: Path | str, role: str) -> np.ndarray:
    """A rigid 4x4 from a text file in `numpy.loadtxt` form (4 rows of 4 numbers), its rotation projected onto the
    nearest one when it is off only by the digits it was written with (WRITTEN_DIGITS_TOLERANCE)."""
    path = Path(path)
    if not path.is_file():
        raise AlignError(f"{role}: no file {path}")
    try:
        T = np.loadtxt(path, ndmin=2)
    except ValueError as error:
        raise AlignError(f"{role}: {path} is not a 4x4 matrix of numbers in numpy.loadtxt form: {error}") from None
    name = f"{role} ({path})"
    # Only the rotation block is projected: any other fault is check_pose's to report (nearest_rigid rewrites the
    # bottom row and turns a reflection into a rotation).
    projectable = T.shape == (4, 4) and np.isfinite(T).all() and np.array_equal(T[3], [0, 0, 0, 1])
    if projectable and np.linalg.det(T[:3, :3]) > 0:
        deviation = float(np.abs(T[:3, :3].T @ T[:3, :3] - np.eye(3)).max())
        if deviation > WRITTEN_DIGITS_TOLERANCE:
            raise AlignError(
                f"{name} is not a rigid transform: R^T R differs from the identity by {deviation:.2g}, more than "
                f"rounding to the digits written can explain ({WRITTEN_DIGITS_TOLERANCE:g}): a scaled or sheared matrix"
            )
        T = nearest_rigid(T)
    return check_pose(T, name)


def _suggestion(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _dataset_truth(spec: str, root: Path) -> datasets.ScanPair:
    name, *scans = spec.split(":")
    if name not in TRUTH_DATASETS:
        raise AlignError(
            f"truth {spec!r}: no such file, and no dataset {name!r}{_suggestion(name, TRUTH_DATASETS)}; "
            f"a truth is a 4x4 text file or DATASET:TARGET:SOURCE with DATASET one of {', '.join(TRUTH_DATASETS)}"
        )
    if len(scans) not in (0, 2) or not all(scans):
        raise AlignError(f"truth {spec!r}: write {name}:TARGET:SOURCE, with {TRUTH_DATASETS[name].scans}")
    return TRUTH_DATASETS[name].load(root, *scans)


def _truth(truth, data_dir, source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, str, list[str]]:
    """The truth as an array, where it came from, and notes on whether the scans are the ones it is the truth of."""
    if not isinstance(truth, str | Path):
        return check_pose(truth, "truth"), "the given array", []
    truth = str(truth)
    if Path(truth).is_file() or (":" not in truth and truth not in TRUTH_DATASETS):
        return read_transform(truth, "truth"), truth, []
    pair = _dataset_truth(truth, datasets.data_dir(data_dir))
    same = [np.array_equal(a, b) for a, b in ((source, pair.source), (target, pair.target))]
    if all(same):
        return pair.T_target_source, truth, []
    swapped = np.array_equal(source, pair.target) and np.array_equal(target, pair.source)
    note = (
        f"SOURCE and TARGET are {truth}'s target and source, swapped: a truth spec is DATASET:TARGET:SOURCE"
        if swapped
        else f"{' and '.join(r for r, s in zip(('SOURCE', 'TARGET'), same, strict=True) if not s)} "
        f"{'is' if same.count(False) == 1 else 'are'} not {truth}'s own: the errors compare with that pair's truth"
    )
    return pair.T_target_source, truth, [note]


def _init(init) -> np.ndarray | None:
    if init is None or not isinstance(init, str | Path):
        return init
    return np.eye(4) if init == "identity" else read_transform(init, "init")


def _frontend(name: str) -> Variant:
    if name not in VARIANTS:
        raise AlignError(f"no front-end {name!r}{_suggestion(name, VARIANTS)}; available: {', '.join(VARIANTS)}")
    return VARIANTS[name]


def _register(source, target, variant: Variant, estimator: str, start, max_iterations: int):
    """(transform, iterations, converged, ignored): the front-end's ICP with `estimator`, or for kiss-icp-own
    kiss-icp's own registration, which has no estimator inside and reports no iterations (None)."""
    if variant.own_registration:
        start = np.eye(4) if start is None else start
        return kiss_icp_own(source, target, start, max_iterations=max_iterations), None, None, ()
    result = frontends.align(
        source,
        target,
        estimator=estimator,
        frontend=variant.frontend,
        init=start,
        max_iterations=max_iterations,
        **dict(variant.options),
    )
    return result.transform, result.iterations, result.converged, result.ignored


def fit(transform: np.ndarray, source: np.ndarray, target: np.ndarray, distance: float) -> tuple[float, float]:
    """(fitness, inlier RMSE) of `transform`: the fraction of source points with a target point within `distance`
    once moved, and the RMS distance of those pairs (NaN when there are none), as open3d's evaluate_registration."""
    distances, _ = cKDTree(target).query(apply(transform, source), distance_upper_bound=distance)
    inliers = distances[np.isfinite(distances)]
    rmse = float(np.sqrt(np.mean(inliers**2))) if len(inliers) else float("nan")
    return len(inliers) / len(source), rmse


def align(
    source_path: Path | str,
    target_path: Path | str,
    *,
    estimator: str = "dq",
    frontend: str = DEFAULT_FRONTEND,
    init: np.ndarray | Path | str | None = None,
    truth: np.ndarray | Path | str | None = None,
    data_dir: Path | str | None = None,
    inlier_distance: float | None = None,
    max_iterations: int = 200,
) -> Alignment:
    """Register the scan at `source_path` to the one at `target_path` (any format `scans.read_scan` reads); points
    at exactly (0, 0, 0), a scanner's no-return markers, are dropped first (a note says how many).

    `frontend` is a front-end variant of the registration experiments (`kinds.registration.VARIANTS`); `init` the
    start pose: a 4x4 array, a text file holding one, "identity", or None for the front-end's own start (the identity,
    or open3d+global's global registration). `truth` is a 4x4 array, a text file, or a dataset pair
    "dataset:target:source" (`TRUTH_DATASETS`, found in `data_dir`: see `datasets.data_dir`), such as
    "bunny:bun000:bun045". `inlier_distance` (default: twice the target's point spacing) is what fitness counts.
    Bad input raises AlignError, ScanFormatError, DatasetError, MissingDataError or InvalidInputError, each saying
    what is wrong; an unknown estimator UnknownEstimatorError.
    """
    estimators.get(estimator)  # an unknown name fails before any scan is read
    variant = _frontend(frontend)
    start = _init(init)
    inlier_distance = positive_option("align", "inlier_distance", inlier_distance)
    source, dropped_source = _scan(source_path, "SOURCE")
    target, dropped_target = _scan(target_path, "TARGET")
    notes = [
        f"dropped {count} points at (0, 0, 0) (no-return markers) from {role}"
        for role, count in (("SOURCE", dropped_source), ("TARGET", dropped_target))
        if count
    ]
    truth_pose, truth_from, truth_notes = (
        _truth(truth, data_dir, source, target) if truth is not None else (None, "", [])
    )
    transform, iterations, converged, ignored = _register(source, target, variant, estimator, start, max_iterations)
    if inlier_distance is None:
        inlier_distance = INLIER_SPACINGS * spacing(target, np.random.default_rng(0))
    fitness, rmse = fit(transform, source, target, inlier_distance)
    errors = pose_errors(transform, truth_pose) if truth_pose is not None else (None, None)
    return Alignment(
        transform=transform,
        iterations=iterations,
        converged=converged,
        fitness=fitness,
        inlier_rmse=rmse,
        inlier_distance=float(inlier_distance),
        estimator=variant.own_registration or estimator,  # kiss-icp-own: its own solve, not `estimator`
        frontend=frontend,
        source_points=len(source),
        target_points=len(target),
        ignored=ignored,
        notes=tuple(notes + truth_notes),
        truth=truth_pose,
        truth_from=truth_from,
        rotation_error_deg=None if errors[0] is None else float(errors[0]),
        translation_error=None if errors[1] is None else float(errors[1]),
    )
