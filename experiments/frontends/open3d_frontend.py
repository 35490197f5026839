"""`open3d`: open3d's KD-tree pairs for local refinement, FPFH features and RANSAC for a global start.

Local pairs come from `open3d.pipelines.registration.evaluate_registration`, which searches a KDTreeFlann of
the target for each moved source point within the gate. The global start matches FPFH features mutually
(nearest neighbours both ways) and runs RANSAC whose hypotheses, minimal 3-point samples, are solved by the
chosen estimator as one batched call per round, then refits the best hypothesis on its inliers.
"""

import numpy as np
from scipy.spatial import cKDTree

from rigidbench.estimators.geometry import apply

from .base import (
    CorrespondenceError,
    Correspondences,
    bool_option,
    int_option,
    positive_option,
    shrink_option,
    spacing,
)


class Open3DFrontend:
    name = "open3d"

    def __init__(
        self,
        *,
        gate: float | None = None,
        shrink: float | None = 3.0,
        min_gate: float | None = None,
        voxel: float | None = None,
        global_registration: bool = False,
        feature_voxel: float | None = None,
        ransac_rounds: int = 60,
        ransac_batch: int = 1000,
        inlier_distance: float | None = None,
        seed: int = 0,
    ) -> None:
        owner = self.name
        self.gate, self.min_gate = positive_option(owner, "gate", gate), positive_option(owner, "min_gate", min_gate)
        self.shrink, self.voxel = shrink_option(owner, shrink), positive_option(owner, "voxel", voxel)
        self.global_registration = bool_option(owner, "global_registration", global_registration)
        self.feature_voxel = positive_option(owner, "feature_voxel", feature_voxel)
        self.ransac_rounds = int_option(owner, "ransac_rounds", ransac_rounds, 1)
        self.ransac_batch = int_option(owner, "ransac_batch", ransac_batch, 1)
        self.inlier_distance = positive_option(owner, "inlier_distance", inlier_distance)
        self.rng = np.random.default_rng(int_option(owner, "seed", seed, 0))
        import open3d

        self.o3d = open3d

    def _cloud(self, points: np.ndarray):
        return self.o3d.geometry.PointCloud(self.o3d.utility.Vector3dVector(np.array(points, order="C")))

    def prepare(self, source: np.ndarray, target: np.ndarray) -> None:
        self.raw_source, self.raw_target = source, target
        source_cloud = self._cloud(source)
        if self.voxel:
            source_cloud = source_cloud.voxel_down_sample(self.voxel)
        self.source_cloud, self.target_cloud = source_cloud, self._cloud(target)
        self.source = np.asarray(source_cloud.points)
        self.target = target
        self.gate = self.gate or 0.25 * float(np.ptp(target, axis=0).max())
        self.min_gate = self.min_gate or 2 * spacing(target, self.rng)
        self._rms = None

    def pairs(self, pose: np.ndarray) -> Correspondences:
        result = self.o3d.pipelines.registration.evaluate_registration(
            self.source_cloud, self.target_cloud, self.gate, pose
        )
        pairs = np.asarray(result.correspondence_set)
        if len(pairs) == 0:
            raise CorrespondenceError(
                f"open3d: no source point lies within the gate ({self.gate:.3g}) of the target; the start may be "
                f"too far from the answer, or the clouds may not overlap"
            )
        model, measured = self.source[pairs[:, 0]], self.target[pairs[:, 1]]
        distances = np.linalg.norm(apply(pose, model) - measured, axis=1)
        self._rms = float(np.sqrt(np.mean(distances**2)))
        return Correspondences(model, measured, np.ones(len(pairs)), distances=distances)

    def observe(self, change: np.ndarray) -> None:
        if self.shrink and self._rms is not None:
            self.gate = min(self.gate, max(self.min_gate, self.shrink * self._rms))

    # --- global registration --------------------------------------------------------------------------

    def _features(self, points: np.ndarray):
        registration, voxel = self.o3d.pipelines.registration, self.feature_voxel
        cloud = self._cloud(points).voxel_down_sample(voxel)
        cloud.estimate_normals(self.o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        feature = registration.compute_fpfh_feature(
            cloud, self.o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100)
        )
        return np.asarray(cloud.points), np.asarray(feature.data).T

    def mutual_matches(self) -> tuple[np.ndarray, np.ndarray]:
        """FPFH feature pairs that are each other's nearest neighbour: (source points, target points)."""
        source_points, source_features = self._features(self.raw_source)
        target_points, target_features = self._features(self.raw_target)
        _, to_target = cKDTree(target_features).query(source_features)
        _, to_source = cKDTree(source_features).query(target_features)
        mutual = np.flatnonzero(to_source[to_target] == np.arange(len(source_features)))
        return source_points[mutual], target_points[to_target[mutual]]

    def initial_pose(self, estimator) -> np.ndarray | None:
        if not self.global_registration:
            return None
        self.feature_voxel = self.feature_voxel or 0.02 * float(np.ptp(self.raw_target, axis=0).max())
        source, target = self.mutual_matches()
        if len(source) < 3:
            raise CorrespondenceError(f"open3d: {len(source)} mutual FPFH matches; RANSAC needs at least 3")
        inlier_distance = self.inlier_distance or 2 * self.feature_voxel
        # The refinement that follows starts from a pose good to about the inlier distance: a wider gate
        # would pair the fragments' non-overlapping parts and pull the pose away again.
        self.gate = min(self.gate, inlier_distance)
        return ransac(
            estimator,
            source,
            target,
            self.rng,
            rounds=self.ransac_rounds,
            batch=self.ransac_batch,
            inlier_distance=inlier_distance,
        )


MIN_TRIANGLE_SHAPE = 0.05
"""A minimal sample is used only when its triangle's area is at least this times its longest side squared: far
from collinear, so that no hypothesis in a batch trips the estimators' degeneracy check."""

EDGE_RATIO = 0.9
"""And when each of its edges has the same length in both clouds to within this ratio (a rigid motion keeps
lengths; open3d's CorrespondenceCheckerBasedOnEdgeLength uses the same test)."""


def _plausible(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which 3-point samples (..., 3, 3) are non-degenerate and length-consistent between clouds."""

    def edges(p):
        return np.linalg.norm(p - np.roll(p, 1, axis=-2), axis=-1)

    ea, eb = edges(a), edges(b)
    area = np.linalg.norm(np.cross(a[..., 1, :] - a[..., 0, :], a[..., 2, :] - a[..., 0, :]), axis=-1) / 2
    shape = area / np.maximum(ea.max(axis=-1), 1e-300) ** 2
    ratio = np.minimum(ea, eb) / np.maximum(np.maximum(ea, eb), 1e-300)
    return (shape >= MIN_TRIANGLE_SHAPE) & (ratio >= EDGE_RATIO).all(axis=-1)


def ransac(
    estimator,
    source: np.ndarray,
    target: np.ndarray,
    rng: np.random.Generator,
    *,
    rounds: int,
    batch: int,
    inlier_distance: float,
    chunk: int = 200,
) -> np.ndarray:
    """The pose with the most pairs within `inlier_distance`, refitted on those inliers.

    Each round draws `batch` minimal samples and solves all plausible ones in one estimator call.
    """
    best_count, best = -1, None
    for _ in range(rounds):
        sample = rng.integers(0, len(source), size=(batch, 3))
        a, b = source[sample], target[sample]
        plausible = _plausible(a, b)
        if not plausible.any():
            continue
        hypotheses = estimator.estimate(a[plausible], b[plausible])
        for start in range(0, len(hypotheses), chunk):
            T = hypotheses[start : start + chunk]
            moved = source @ np.swapaxes(T[:, :3, :3], -1, -2) + T[:, None, :3, 3]
            counts = (np.linalg.norm(moved - target, axis=-1) < inlier_distance).sum(axis=1)
            if counts.max() > best_count:
                best_count, best = int(counts.max()), T[int(np.argmax(counts))]
    if best is None or best_count < 3:
        raise CorrespondenceError(f"open3d: RANSAC found no hypothesis with 3 inliers in {rounds} rounds")
    inliers = np.linalg.norm(apply(best, source) - target, axis=1) < inlier_distance
    return estimator.estimate(source[inliers], target[inliers])
