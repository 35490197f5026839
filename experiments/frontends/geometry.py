"""Point-cloud helpers shared by the front-ends: voxel downsampling and normals, without dense matrices."""

import hashlib

import numpy as np
from scipy.spatial import cKDTree


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """The centroid of the points in each occupied voxel of edge `voxel`."""
    keys = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse, points)
    return sums / counts[:, None]


_NORMALS: dict[tuple[bytes, int], np.ndarray] = {}
"""Normals of recently seen clouds: an experiment registers one pair with every estimator, and the normals of
its clouds are the same each time."""


def estimate_normals(points: np.ndarray, tree: cKDTree, neighbours: int = 12) -> np.ndarray:
    """Unit normals from the smallest principal direction of each point's neighbourhood (unoriented)."""
    key = (hashlib.blake2b(np.ascontiguousarray(points).tobytes(), digest_size=16).digest(), neighbours)
    if key not in _NORMALS:
        if len(_NORMALS) >= 8:
            _NORMALS.pop(next(iter(_NORMALS)))
        _NORMALS[key] = _principal_normals(points, tree, neighbours)
        _NORMALS[key].flags.writeable = False
    return _NORMALS[key]


def _principal_normals(points: np.ndarray, tree: cKDTree, neighbours: int) -> np.ndarray:
    _, index = tree.query(points, k=min(neighbours, len(points)))
    neighbourhood = points[index] - points[index].mean(axis=1, keepdims=True)
    covariance = np.swapaxes(neighbourhood, -1, -2) @ neighbourhood
    return np.linalg.eigh(covariance)[1][..., :, 0]
