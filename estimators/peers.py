"""The libraries people use, as estimator plugins: open3d, scipy and evo.

They are registered through this distribution's own entry points (pyproject.toml), exactly as an external
package would register, so each appears only when its library imports; a missing library makes the class
raise `PluginUnavailableError` and the registry skips it quietly. rigidbench validates the inputs before these
solvers run (so open3d never sees an empty or NaN correspondence set). None of the libraries solves a batch in
one call: each plugin loops over the problems of a batch, which the benchmarks and Fig. 4 make visible.
"""

import numpy as np

from .errors import DegenerateInputError, PluginUnavailableError
from .geometry import homogeneous


def _each_problem(model_points: np.ndarray, fit, *arrays: np.ndarray) -> np.ndarray:
    batch_shape = model_points.shape[:-2]
    out = np.empty((*batch_shape, 4, 4))
    for index in np.ndindex(batch_shape):
        out[index] = fit(model_points[index], *(a[index] for a in arrays))
    return out


class Open3DUmeyama:
    summary = "open3d TransformationEstimationPointToPoint (Umeyama): one call per problem, no weights"
    reference = (
        "Q.-Y. Zhou, J. Park, V. Koltun, Open3D: A modern library for 3D data processing, arXiv:1801.09847, 2018; "
        "S. Umeyama, IEEE TPAMI 13(4):376-380, 1991"
    )
    supports_directions = False
    supports_weights = False

    def __init__(self) -> None:
        try:
            import open3d
        except ImportError as error:
            raise PluginUnavailableError(f"open3d does not import ({error}); pip install open3d-cpu") from error
        self._o3d = open3d
        self._estimation = open3d.pipelines.registration.TransformationEstimationPointToPoint(with_scaling=False)

    def _fit(self, model: np.ndarray, measured: np.ndarray) -> np.ndarray:
        vectors = self._o3d.utility.Vector3dVector  # needs its own contiguous, writeable copy
        source = self._o3d.geometry.PointCloud(vectors(np.array(model, order="C")))
        target = self._o3d.geometry.PointCloud(vectors(np.array(measured, order="C")))
        pairs = self._o3d.utility.Vector2iVector(np.repeat(np.arange(len(model), dtype=np.int32)[:, None], 2, 1))
        return np.asarray(self._estimation.compute_transformation(source, target, pairs))

    def estimate(self, model_points, measured_points, **_) -> np.ndarray:
        return _each_problem(model_points, self._fit, measured_points)


class ScipyKabsch:
    summary = "scipy Rotation.align_vectors on centred points (and directions), weighted: one call per problem"
    reference = (
        "P. Virtanen et al., SciPy 1.0, Nature Methods 17:261-272, 2020; W. Kabsch, Acta Cryst. A32:922-923, 1976; "
        "F. L. Markley, J. Astronautical Sci. 36(3):245-258, 1988"
    )
    supports_directions = True

    def __init__(self) -> None:
        from scipy.spatial.transform import Rotation

        self._rotation = Rotation

    def _fit(self, model, measured, point_weights, model_directions, measured_directions, direction_weights):
        # Wahba's problem over centred points and directions together is the rotation part of the joint cost.
        model_centroid = point_weights @ model / point_weights.sum()
        measured_centroid = point_weights @ measured / point_weights.sum()
        rotation, _ = self._rotation.align_vectors(
            np.concatenate([measured - measured_centroid, measured_directions]),
            np.concatenate([model - model_centroid, model_directions]),
            weights=np.concatenate([point_weights, direction_weights]),
        )
        R = rotation.as_matrix()
        return homogeneous(R, measured_centroid - R @ model_centroid)

    def estimate(
        self,
        model_points,
        measured_points,
        *,
        point_weights,
        model_directions=None,
        measured_directions=None,
        direction_weights=None,
    ) -> np.ndarray:
        if model_directions is None:
            empty = np.zeros((*model_points.shape[:-2], 0, 3))
            model_directions = measured_directions = empty
            direction_weights = np.zeros(empty.shape[:-1])
        arrays = (measured_points, point_weights, model_directions, measured_directions, direction_weights)
        return _each_problem(model_points, self._fit, *arrays)


class EvoUmeyama:
    summary = "evo's umeyama_alignment (Umeyama 1991, eqs. 34-43): one call per problem, no weights"
    reference = (
        "M. Grupp, evo: Python package for the evaluation of odometry and SLAM, github.com/MichaelGrupp/evo, 2017; "
        "S. Umeyama, IEEE TPAMI 13(4):376-380, 1991"
    )
    supports_directions = False
    supports_weights = False

    def __init__(self) -> None:
        try:
            from evo.core.geometry import GeometryException, umeyama_alignment
        except ImportError as error:
            raise PluginUnavailableError(f"evo is not installed ({error}); pip install evo") from error
        self._umeyama, self._refusal = umeyama_alignment, GeometryException

    def _fit(self, model: np.ndarray, measured: np.ndarray) -> np.ndarray:
        try:
            R, t, _ = self._umeyama(model.T, measured.T, with_scale=False)
        except self._refusal as error:
            # evo's own refusal: its rank test compares singular values with machine epsilon in absolute terms.
            raise DegenerateInputError(f"evo's umeyama_alignment refuses the problem: {error}") from None
        return homogeneous(R, t)

    def estimate(self, model_points, measured_points, **_) -> np.ndarray:
        return _each_problem(model_points, self._fit, measured_points)
