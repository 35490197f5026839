"""An external estimator plugin for rigidbench: weighted Kabsch, written from scratch.

rigidbench validates the inputs before calling `estimate` (shapes, finiteness, weights, degeneracy), so the
plugin only does the maths; the arrays arrive as float64 with one batch shape and weights filled in.
"""

import numpy as np


class WeightedKabsch:
    summary = "Weighted Kabsch SVD fit (example plugin)"
    reference = (
        "W. Kabsch, A solution for the best rotation to relate two sets of vectors, Acta Cryst. A32:922-923, 1976"
    )
    supports_directions = False

    def estimate(self, model_points, measured_points, *, point_weights, **_):
        w = point_weights[..., None]
        model_centroid = (w * model_points).sum(-2) / w.sum(-2)
        measured_centroid = (w * measured_points).sum(-2) / w.sum(-2)
        H = np.swapaxes(w * (model_points - model_centroid[..., None, :]), -1, -2) @ (
            measured_points - measured_centroid[..., None, :]
        )
        U, _, Vt = np.linalg.svd(H)
        d = np.sign(np.linalg.det(np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)))
        fix = np.stack([np.ones_like(d), np.ones_like(d), d], -1)
        R = (np.swapaxes(Vt, -1, -2) * fix[..., None, :]) @ np.swapaxes(U, -1, -2)
        T = np.zeros((*R.shape[:-2], 4, 4))
        T[..., :3, :3] = R
        T[..., :3, 3] = measured_centroid - (R @ model_centroid[..., None])[..., 0]
        T[..., 3, 3] = 1
        return T
