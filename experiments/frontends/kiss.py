"""`kiss-icp`: kiss-icp's voxelisation, adaptive threshold and voxel hash map as a front-end.

kiss-icp's Python API returns poses, not pairs, so pairs are made through its map: the target goes into a
`VoxelHashMap`, and each moved source point (voxel-downsampled with kiss-icp's own function) is paired with
the nearest point of `map.point_cloud()` within 3 sigma when that point lies in the 27 voxels around the
source point's voxel, the neighbourhood kiss-icp's hash map searches; each pair is weighted with kiss-icp's
Geman-McClure kernel w = k^2 / (k + r^2)^2 with k = sigma / 3 (as in its Registration.cpp; it adds a length to
a squared length, so how much it down-weights depends on the data's units). sigma is kiss-icp's adaptive
threshold, which kiss-icp adapts between frames from each registration's deviation and keeps fixed within
one; a single pairwise registration therefore runs at its initial value, as kiss-icp's own registration does.
(Updating it every iteration, tried on the Feeder pair, narrows the kernel faster than the pose converges and
stalls about 1 degree off.)
`kiss_icp_own` runs kiss-icp's own registration on the same map and source, as a peer.
"""

import numpy as np
from scipy.spatial import cKDTree

from rigidbench.estimators.geometry import apply

from .base import CorrespondenceError, Correspondences, check_pose, int_option, positive_option, real_option


class KissICPFrontend:
    name = "kiss-icp"

    def __init__(
        self,
        *,
        voxel: float | None = None,
        max_points_per_voxel: int = 20,
        initial_threshold: float | None = None,
    ) -> None:
        self.voxel = positive_option(self.name, "voxel", voxel)
        self.max_points_per_voxel = int_option(self.name, "max_points_per_voxel", max_points_per_voxel, 1)
        self.initial_threshold = positive_option(self.name, "initial_threshold", initial_threshold)
        from kiss_icp import mapping, threshold, voxelization
        from kiss_icp.config import KISSConfig

        self._mapping, self._threshold, self._voxelization, self._config = mapping, threshold, voxelization, KISSConfig

    def prepare(self, source: np.ndarray, target: np.ndarray) -> None:
        extent = float(np.ptp(target, axis=0).max())
        self.voxel = self.voxel or extent / 100
        down = self._voxelization.voxel_down_sample
        # kiss-icp keeps frames at half a voxel for the map and registers at 1.5 voxels (KissICP.voxelize).
        self.source = down(np.array(source, order="C"), 1.5 * self.voxel)
        self.map = self._mapping.VoxelHashMap(
            voxel_size=self.voxel, max_distance=10 * extent, max_points_per_voxel=self.max_points_per_voxel
        )
        self.map.add_points(down(np.array(target, order="C"), 0.5 * self.voxel))
        self.map_points = self.map.point_cloud()
        self.tree = cKDTree(self.map_points)
        config = self._config()
        config.adaptive_threshold.initial_threshold = self.initial_threshold or 0.05 * extent
        config.data.max_range = extent
        self.threshold = self._threshold.AdaptiveThreshold(config)

    def sigma(self) -> float:
        return float(self.threshold.get_threshold())

    def pairs(self, pose: np.ndarray) -> Correspondences:
        sigma = self.sigma()
        moved = apply(pose, self.source)
        distances, index = self.tree.query(moved, distance_upper_bound=3 * sigma)
        found = np.isfinite(distances)
        voxel_of = lambda p: np.floor(p / self.voxel)  # noqa: E731
        near = np.zeros(len(moved), bool)
        near[found] = np.abs(voxel_of(self.map_points[index[found]]) - voxel_of(moved[found])).max(axis=1) <= 1
        keep = np.flatnonzero(near)
        if len(keep) == 0:
            raise CorrespondenceError(
                f"kiss-icp: no source point lies within 3 sigma ({3 * sigma:.3g}) of the voxel map; the start may be "
                f"too far from the answer, or the clouds may not overlap"
            )
        kernel = sigma / 3
        weights = kernel**2 / (kernel + distances[keep] ** 2) ** 2
        return Correspondences(
            self.source[keep], self.map_points[index[keep]], weights / weights.max(), distances=distances[keep]
        )

    def observe(self, change: np.ndarray) -> None:
        """Nothing: within one registration kiss-icp keeps its threshold (see the module notes)."""

    def initial_pose(self, estimator) -> None:
        return None


def kiss_icp_own(
    source: np.ndarray,
    target: np.ndarray,
    init: np.ndarray,
    *,
    max_iterations: int = 500,
    convergence: float = 1e-4,
    **options,
) -> np.ndarray:
    """kiss-icp's own registration of `source` to the voxel map of `target`, from `init` (a rigid 4x4 transform)."""
    from kiss_icp.registration import Registration

    # kiss-icp's Sophus aborts the whole process on a rotation that is not orthogonal to ~1e-5: check_pose refuses
    # any start that far off (its tolerance is 1e-9), and the other arguments are checked before kiss-icp sees them.
    init = check_pose(init)
    max_iterations = int_option("kiss-icp registration", "max_iterations", max_iterations, 1)
    convergence = real_option("kiss-icp registration", "convergence", convergence, lambda v: v > 0, "a number > 0")
    frontend = KissICPFrontend(**options)
    frontend.prepare(source, target)
    sigma = frontend.sigma()
    registration = Registration(max_num_iterations=max_iterations, convergence_criterion=convergence)
    return np.asarray(
        registration.align_points_to_map(
            points=frontend.source,
            voxel_map=frontend.map,
            initial_guess=init,
            max_correspondance_distance=3 * sigma,
            kernel=sigma / 3,
        )
    )
