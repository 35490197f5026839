"""The absolute and relative pose errors (APE, RPE) and their statistics, as evo 1.38.1 defines them in
evo/core/metrics.py: `APE` (:409, Kuemmerle et al. 2009's error pose E_i = P_i^-1 Q_i), `RPE` (:201, the TUM RGB-D
benchmark's E_i = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), Sturm et al. 2012), the pose relations that reduce E_i to one number
(`PoseRelation`, :64) and the statistics (`PE.get_statistic`, :143). Q are the reference poses, P the (aligned)
estimate's, paired pose by pose (`associate.pair`)."""

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .alignment import Alignment
from .errors import DeltaError, TrajectoryError
from .io import Trajectory

RELATIONS = {
    "translation_part": "m",
    "point_distance": "m",
    "rotation_part": "none",
    "rotation_angle_rad": "rad",
    "rotation_angle_deg": "deg",
    "full_transformation": "none",
}
"""evo's pose relations by the name of `metrics.PoseRelation` (evo/core/metrics.py:64), with their unit."""

UNITS = ("frames", "m")
"""The units of an RPE delta."""

REL_DELTA_TOL = 0.1
"""With all pairs and a delta in metres, a pair's path may differ from the delta by this fraction of it (evo's
`rel_delta_tol`, evo/core/metrics.py:212)."""


@dataclass(frozen=True)
class PoseError:
    """One metric's errors, one per pose (APE) or pair (RPE), and how they were computed."""

    metric: str  # "APE" or "RPE"
    relation: str
    errors: np.ndarray
    alignment: Alignment
    reference: str
    estimate: str
    pairs: np.ndarray | None = None  # (M, 2) the RPE's (i, j)
    delta: float | None = None
    unit: str | None = None
    pairs_from: str | None = None  # "estimate" (evo's default) or "reference"
    all_pairs: bool = False

    @property
    def statistics(self) -> dict[str, float]:
        """evo's statistics under evo's names, in its order (`StatisticsType`, evo/core/metrics.py:53;
        `get_statistic`, :143): the standard deviation is numpy's population one, sse the sum of squares."""
        e = self.errors
        return {
            "rmse": math.sqrt(float(np.mean(e**2))),
            "mean": float(np.mean(e)),
            "median": float(np.median(e)),
            "std": float(np.std(e)),
            "min": float(np.min(e)),
            "max": float(np.max(e)),
            "sse": float(np.sum(e**2)),
        }

    def title(self) -> str:
        what = f"{self.metric} w.r.t. {self.relation} ({RELATIONS[self.relation]})"
        if self.metric == "RPE":
            kind = "all pairs" if self.all_pairs else "consecutive pairs"
            what += f", delta {self.delta:g} {self.unit}, {len(self.errors)} {kind} chosen on the {self.pairs_from}"
        aligned = self.alignment.mode if self.alignment.estimator is None else f"{self.alignment.mode} by "
        aligned += self.alignment.estimator or ""
        return f"{what}, alignment {aligned}"

    def summary(self) -> str:
        """The statistics as evo's command line prints them, under a title."""
        lines = [self.title(), f"reference {self.reference}", f"estimate  {self.estimate}"]
        if self.alignment.scale_source != "none":
            lines.append(f"scale {self.alignment.scale:.12g} ({self.alignment.scale_source})")
        lines += [f"{name:>8} {value:.10g}" for name, value in self.statistics.items()]
        return "\n".join(lines)

    def as_json(self) -> dict:
        """evo's result layout: `stats` under evo's names (its stats.json) and `info`."""
        info = {
            "title": self.title(),
            "metric": self.metric,
            "relation": self.relation,
            "ref_name": self.reference,
            "est_name": self.estimate,
            "count": len(self.errors),
            "alignment": self.alignment.as_json(),
        }
        if self.metric == "RPE":
            info |= {
                "delta": self.delta,
                "delta_unit": self.unit,
                "pairs_from": self.pairs_from,
                "all_pairs": self.all_pairs,
            }
        return {"stats": self.statistics, "info": info}


def _inverse(poses: np.ndarray) -> np.ndarray:
    """[R | t]^-1 = [R^T | -R^T t], as evo's `lie.se3_inverse` (evo/core/lie_algebra.py:136): the transpose, not
    a matrix inverse, so a rotation rounded off orthonormal is inverted as evo inverts it."""
    inverse = np.tile(np.eye(4), (len(poses), 1, 1))
    Rt = np.swapaxes(poses[:, :3, :3], 1, 2)
    inverse[:, :3, :3] = Rt
    inverse[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, poses[:, :3, 3])
    return inverse


def _reduce(E: np.ndarray, relation: str) -> np.ndarray:
    """Each error pose E_i (N, 4, 4) as the relation's number (evo/core/metrics.py:378-403 for the RPE, :489-513
    for the APE): the norm of its translation; ||R_i - I||_F; ||E_i - I||_F; or its rotation angle, the norm of
    the rotation vector of scipy's `Rotation.from_matrix`, as evo's `lie.so3_log_angle` (lie_algebra.py:89)."""
    if relation == "translation_part":
        return np.linalg.norm(E[:, :3, 3], axis=1)
    if relation == "rotation_part":
        return np.linalg.norm(E[:, :3, :3] - np.eye(3), axis=(1, 2))
    if relation == "full_transformation":
        return np.linalg.norm(E - np.eye(4), axis=(1, 2))
    angle = np.linalg.norm(Rotation.from_matrix(E[:, :3, :3]).as_rotvec(), axis=1)
    return np.rad2deg(angle) if relation == "rotation_angle_deg" else angle


def _check(reference: Trajectory, estimate: Trajectory, relation: str) -> None:
    if relation not in RELATIONS:
        raise TrajectoryError(f"unknown pose relation {relation!r}; the relations are {', '.join(RELATIONS)}")
    if len(reference) != len(estimate):
        raise TrajectoryError(
            f"{reference.path} and {estimate.path} are not paired: {len(reference)} and {len(estimate)} poses"
        )


def ape(
    reference: Trajectory, estimate: Trajectory, alignment: Alignment, relation: str = "translation_part"
) -> PoseError:
    """The APE of the paired, aligned `estimate` (evo/core/metrics.py:409): E_i = P_i^-1 Q_i reduced by
    `relation`; for the translation part and the point distance, ||p_i - q_i|| (evo computes both from the
    positions alone, :470)."""
    _check(reference, estimate, relation)
    if relation in ("translation_part", "point_distance"):
        errors = np.linalg.norm(estimate.positions - reference.positions, axis=1)
    else:
        errors = _reduce(_inverse(estimate.poses) @ reference.poses, relation)
    return PoseError("APE", relation, errors, alignment, str(reference.path), str(estimate.path))


def pairs_by_frames(count: int, delta: int, all_pairs: bool) -> np.ndarray:
    """evo's `filters.filter_pairs_by_index` (evo/core/filters.py:40): (i, i + delta) for every i, or for i
    stepping by delta from 0 (consecutive pairs, each ending where the next begins)."""
    if all_pairs:
        starts = np.arange(max(count - delta, 0))
        return np.stack([starts, starts + delta], axis=1)
    ids = np.arange(0, count, delta)
    return np.stack([ids[:-1], ids[1:]], axis=1)


def pairs_by_path(positions: np.ndarray, delta: float, all_pairs: bool) -> np.ndarray:
    """evo's `filters.filter_pairs_by_path` (evo/core/filters.py:61). Consecutive pairs: walking the path from
    pose 0, a pair ends at the first pose whose path from the pair's start reaches delta, and the next starts
    there. All pairs: for every i, the later pose j whose path length from i is nearest to delta (the first of
    equals), kept when within REL_DELTA_TOL * delta of it."""
    legs = np.linalg.norm(positions[1:] - positions[:-1], axis=1)
    if all_pairs:
        distances = np.concatenate(([0.0], np.cumsum(legs)))
        tol, pairs = delta * REL_DELTA_TOL, []
        for i in range(len(distances) - 1):
            off = np.abs(distances[i + 1 :] - distances[i] - delta)
            k = int(np.argmin(off))
            if off[k] <= tol:
                pairs.append((i, i + 1 + k))
        return np.array(pairs, dtype=int).reshape(-1, 2)
    ids, path = [0], 0.0
    for i, leg in enumerate(legs.tolist(), start=1):
        path += leg  # summed leg by leg and restarted at each pair, as evo's loop: the sums decide the pairs
        if path >= delta:
            ids.append(i)
            path = 0.0
    return np.stack([ids[:-1], ids[1:]], axis=1)


def _pairs(trajectory: Trajectory, delta: float, unit: str, all_pairs: bool) -> np.ndarray:
    if unit not in UNITS:
        raise DeltaError(f"unknown delta unit {unit!r}; the units are {', '.join(UNITS)}")
    if delta <= 0 or (unit == "frames" and delta != int(delta)):
        raise DeltaError(f"delta {delta:g} {unit}: a delta is a positive number (a whole one in frames)")
    if unit == "frames":
        pairs = pairs_by_frames(len(trajectory), int(delta), all_pairs)
        if not len(pairs):
            raise DeltaError(
                f"delta {int(delta)} frames is longer than {trajectory.path}: it has {len(trajectory)} poses, so no "
                "pair of frames is that far apart"
            )
        return pairs
    pairs = pairs_by_path(trajectory.positions, delta, all_pairs)
    if not len(pairs):
        length = float(np.sum(np.linalg.norm(np.diff(trajectory.positions, axis=0), axis=1)))
        raise DeltaError(
            f"delta {delta:g} m selects no pair of poses of {trajectory.path}: its path is {length:.6g} m long"
            + ("" if length >= delta else ", shorter than the delta")
        )
    return pairs


def rpe(
    reference: Trajectory,
    estimate: Trajectory,
    alignment: Alignment,
    delta: float,
    unit: str = "frames",
    relation: str = "translation_part",
    all_pairs: bool = False,
    pairs_from_reference: bool = False,
) -> PoseError:
    """The RPE of the paired, aligned `estimate` (evo/core/metrics.py:201): for pairs (i, j) a delta apart,
    E_i = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) reduced by `relation`; the point distance is | ||q_i - q_j|| -
    ||p_i - p_j|| | (:314). Pairs are chosen on the estimate (evo's default) or on the reference
    (`pairs_from_reference`, :302): by frames or by path length in metres, consecutive or all."""
    _check(reference, estimate, relation)
    pairs = _pairs(reference if pairs_from_reference else estimate, delta, unit, all_pairs)
    i, j = pairs[:, 0], pairs[:, 1]
    if relation == "point_distance":
        errors = np.abs(
            np.linalg.norm(reference.positions[i] - reference.positions[j], axis=1)
            - np.linalg.norm(estimate.positions[i] - estimate.positions[j], axis=1)
        )
    else:
        Q = _inverse(reference.poses[i]) @ reference.poses[j]
        P = _inverse(estimate.poses[i]) @ estimate.poses[j]
        errors = _reduce(_inverse(Q) @ P, relation)
    pairs_from = "reference" if pairs_from_reference else "estimate"
    names = str(reference.path), str(estimate.path)
    return PoseError("RPE", relation, errors, alignment, *names, pairs, float(delta), unit, pairs_from, all_pairs)
