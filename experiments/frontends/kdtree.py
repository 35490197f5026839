"""`kdtree`: nearest neighbours from scipy's cKDTree, a distance gate, optional trimming and normals."""

import numpy as np
from scipy.spatial import cKDTree

from rigidbench.estimators.geometry import apply

from .base import (
    CorrespondenceError,
    Correspondences,
    bool_option,
    int_option,
    positive_option,
    real_option,
    shrink_option,
    spacing,
)
from .geometry import estimate_normals, voxel_downsample

NORMAL_SIGMA = 0.1
"""Assumed noise of an estimated normal, per component (measured on the bunny: median 4 degrees between
corresponding normals). The direction weight is spacing^2 / NORMAL_SIGMA^2, taking the point spacing as the
points' noise, so that points and normals enter the cost in proportion to their expected variances. (The
current residual would be the wrong scale: early on it measures the misalignment, and normals of wrong
pairs would then outweigh the points.)"""


class KDTreeFrontend:
    """Pairs each (downsampled) source point with its nearest target point within a gate.

    The gate starts at `gate` (default a quarter of the target's extent) and, with `shrink`, shrinks to
    shrink x the RMS pair distance of the last iteration, never growing and never below `min_gate` (default
    twice the target's point spacing); `trim` drops that fraction of the longest pairs. With `normals`, each
    pair also gives a direction pair: the source and target normals (PCA of `neighbours` points), oriented to
    agree.
    """

    name = "kdtree"

    def __init__(
        self,
        *,
        gate: float | None = None,
        shrink: float | None = 3.0,
        min_gate: float | None = None,
        trim: float = 0.0,
        voxel: float | None = None,
        normals: bool = False,
        neighbours: int = 12,
        seed: int = 0,
    ) -> None:
        owner = self.name
        self.gate, self.min_gate = positive_option(owner, "gate", gate), positive_option(owner, "min_gate", min_gate)
        self.shrink, self.voxel = shrink_option(owner, shrink), positive_option(owner, "voxel", voxel)
        self.trim = real_option(owner, "trim", trim, lambda v: 0 <= v < 1, "a fraction in [0, 1)")
        self.normals = bool_option(owner, "normals", normals)
        # A normal is the smallest principal direction of the neighbourhood: it takes 3 points to span a plane.
        self.neighbours = int_option(owner, "neighbours", neighbours, 3)
        self.rng = np.random.default_rng(int_option(owner, "seed", seed, 0))

    def prepare(self, source: np.ndarray, target: np.ndarray) -> None:
        self.source = voxel_downsample(source, self.voxel) if self.voxel else source
        self.target = target
        self.tree = cKDTree(target)
        self.gate = self.gate or 0.25 * float(np.ptp(target, axis=0).max())
        self.min_gate = self.min_gate or 2 * spacing(target, self.rng, tree=self.tree)
        if self.normals:
            self.source_normals = estimate_normals(self.source, cKDTree(self.source), self.neighbours)
            self.target_normals = estimate_normals(target, self.tree, self.neighbours)
        self._rms = None

    def pairs(self, pose: np.ndarray) -> Correspondences:
        distances, index = self.tree.query(apply(pose, self.source), distance_upper_bound=self.gate)
        keep = np.flatnonzero(np.isfinite(distances))
        if len(keep) == 0:
            raise CorrespondenceError(
                f"kdtree: no source point lies within the gate ({self.gate:.3g}) of the target; the start may be "
                f"too far from the answer, or the clouds may not overlap"
            )
        if self.trim:
            keep = keep[np.argsort(distances[keep])[: max(1, round(len(keep) * (1 - self.trim)))]]
        distances = distances[keep]
        self._rms = float(np.sqrt(np.mean(distances**2)))
        pairs = {
            "model_points": self.source[keep],
            "measured_points": self.target[index[keep]],
            "point_weights": np.ones(len(keep)),
            "distances": distances,
        }
        if self.normals:
            source_normals = self.source_normals[keep]
            target_normals = self.target_normals[index[keep]]
            agree = np.sign(np.einsum("ij,ij->i", source_normals @ pose[:3, :3].T, target_normals))
            weight = (self.min_gate / 2) ** 2 / NORMAL_SIGMA**2
            pairs |= {
                "model_directions": source_normals,
                "measured_directions": target_normals * np.where(agree == 0, 1, agree)[:, None],
                "direction_weights": np.full(len(keep), weight),
            }
        return Correspondences(**pairs)

    def observe(self, change: np.ndarray) -> None:
        if self.shrink and self._rms is not None:
            self.gate = min(self.gate, max(self.min_gate, self.shrink * self._rms))

    def initial_pose(self, estimator) -> None:
        return None
