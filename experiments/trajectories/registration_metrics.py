"""RRE, RTE and registration recall for a set of pairwise registrations, and 3DMatch's information-matrix criterion.

    from rigidbench.experiments.trajectories.registration_metrics import registration_recall
    registration_recall(estimates, truths, preset="kitti").recall  # (N, 4, 4) each

The sources of each definition and the choices made where the tools differ are in docs/design.md, "Trajectory drift
and registration recall".
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import TrajectoryError

ORTHONORMAL_TOLERANCE = 1e-3
"""How far from the identity R^T R may be before a pose is refused, as `align.WRITTEN_DIGITS_TOLERANCE`: poses read
from text are orthonormal only to the digits written (KITTI 00's ground truth: 2e-7, ORB-SLAM2's: 8e-7), while a
scale of 1.001 or a shear is off by more."""


class InvalidPoseError(TrajectoryError):
    """A pose that is not a rigid transform (shape, NaN, scale, shear, reflection); the message names the pose."""


@dataclass(frozen=True)
class Thresholds:
    rotation_deg: float
    translation_m: float
    source: str


PRESETS = {
    "3dmatch": Thresholds(15.0, 0.3, "Deep Global Registration (Choy, Dong, Koltun, CVPR 2020), on 3DMatch"),
    "kitti": Thresholds(5.0, 2.0, "GeoTransformer, experiments/geotransformer.kitti.*/config.py (_C.eval)"),
}
"""A pair counts as registered when RRE < rotation_deg and RTE < translation_m, strictly, as GeoTransformer's KITTI
eval.py tests `rre < cfg.eval.rre_threshold and rte < cfg.eval.rte_threshold`."""

INFORMATION_THRESHOLD_M = 0.2
"""3DMatch's tau: a pair is registered when its approximate RMSE is at most 0.2 m (evaluate.m: p <= err2 = 0.04)."""


@dataclass(frozen=True)
class Recall:
    recall: float  # the fraction of pairs registered
    registered: np.ndarray  # (N,) bool
    errors: dict[str, np.ndarray]  # per pair: rre_deg and rte, or information_rmse


def check_poses(poses, name: str) -> np.ndarray:
    """`poses` as a float array (..., 4, 4) of rigid transforms, or a InvalidPoseError naming the first bad pose."""
    T = np.asarray(poses, dtype=float)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise InvalidPoseError(f"{name}: expected 4x4 poses, got an array of shape {T.shape}")
    flat = T.reshape(-1, 4, 4)

    def where(i: int) -> str:
        return f"{name} pose {i}" if T.ndim > 2 else name

    finite = np.isfinite(flat).all(axis=(1, 2))
    if not finite.all():
        raise InvalidPoseError(f"{where(np.argmin(finite))} is not finite (NaN or inf)")
    bottom = np.abs(flat[:, 3] - (0, 0, 0, 1)).max(axis=1) > ORTHONORMAL_TOLERANCE
    if bottom.any():
        i = np.argmax(bottom)
        raise InvalidPoseError(f"{where(i)}: the bottom row is {flat[i, 3]}, not 0 0 0 1")
    R = flat[:, :3, :3]
    off = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    if (off > ORTHONORMAL_TOLERANCE).any():
        i = np.argmax(off > ORTHONORMAL_TOLERANCE)
        raise InvalidPoseError(
            f"{where(i)}: the rotation block is not orthonormal "
            f"(|R^T R - I| = {off[i]:.2g} > {ORTHONORMAL_TOLERANCE:g})"
        )
    det = np.linalg.det(R)
    if (det < 0).any():
        i = np.argmax(det < 0)
        raise InvalidPoseError(f"{where(i)}: the rotation block is a reflection (det {det[i]:.3g})")
    return T


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """The angle in radians of rotations (..., 3, 3), as atan2(|skew part| / 2, (trace - 1) / 2).

    sin and cos of the angle both come from the matrix, so the angle is accurate to about 1e-16 rad everywhere; the
    arccos of the trace term alone loses half the digits near 0 and near 180 degrees, where its slope is infinite (an
    angle of 1e-9 rad comes out as 0).
    """
    R = np.asarray(R, dtype=float)
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    return np.arctan2(np.linalg.norm(skew, axis=-1) / 2, (trace - 1) / 2)


def relative_rotation_error_deg(R_est: np.ndarray, R_gt: np.ndarray) -> np.ndarray:
    """RRE: the angle of R_gt^T R_est in degrees (GeoTransformer's `compute_relative_rotation_error` writes it as
    arccos((tr(R_est^T R_gt) - 1) / 2), the same angle; here computed stably by `rotation_angle`)."""
    return np.degrees(rotation_angle(np.swapaxes(np.asarray(R_gt, dtype=float), -1, -2) @ R_est))


def relative_translation_error(t_est: np.ndarray, t_gt: np.ndarray) -> np.ndarray:
    """RTE: |t_est - t_gt| in the data's units (GeoTransformer's `compute_relative_translation_error`)."""
    return np.linalg.norm(np.asarray(t_est, dtype=float) - t_gt, axis=-1)


def _pairs(estimates, truths) -> tuple[np.ndarray, np.ndarray]:
    T_est = check_poses(estimates, "estimate").reshape(-1, 4, 4)
    T_gt = check_poses(truths, "ground truth").reshape(-1, 4, 4)
    if len(T_est) != len(T_gt):
        raise InvalidPoseError(f"{len(T_est)} estimates for {len(T_gt)} ground-truth poses: give one estimate per pair")
    if not len(T_est):
        raise InvalidPoseError("no pairs: the recall of an empty set is undefined")
    return T_est, T_gt


def registration_recall(estimates, truths, preset: str | tuple[float, float] = "3dmatch") -> Recall:
    """The fraction of pairs with RRE < rotation_deg and RTE < translation_m, under a named preset of `PRESETS` or
    (degrees, metres)."""
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise TrajectoryError(f"unknown recall preset {preset!r}: choose one of {', '.join(PRESETS)} or (deg, m)")
        rotation_deg, translation_m = PRESETS[preset].rotation_deg, PRESETS[preset].translation_m
    else:
        rotation_deg, translation_m = preset
    T_est, T_gt = _pairs(estimates, truths)
    rre = relative_rotation_error_deg(T_est[:, :3, :3], T_gt[:, :3, :3])
    rte = relative_translation_error(T_est[:, :3, 3], T_gt[:, :3, 3])
    registered = (rre < rotation_deg) & (rte < translation_m)
    return Recall(float(registered.mean()), registered, {"rre_deg": rre, "rte": rte})


def information_error(estimate: np.ndarray, truth: np.ndarray, information: np.ndarray) -> np.ndarray:
    """3DMatch's squared error e^T Info e / Info[0,0] of pairs (..., 4, 4) with information matrices (..., 6, 6).

    e = (t, q_xyz) of inv(truth) @ estimate, q_xyz the vector part of its unit quaternion with w >= 0 (Choi, Zhou,
    Koltun, CVPR 2015; 3DMatch's evaluate.m, `mrComputeTransformationError`, whose dcm2quat returns the vector part
    of the transposed matrix and negates it back). With Info = sum_p G_p^T G_p over the overlap's points (see
    `information_matrix`) and Info[0,0] their count, this is the mean squared displacement of those points under
    the residual motion, to first order in it: the square of an RMSE.
    """
    T = np.linalg.inv(np.asarray(truth, dtype=float)) @ estimate
    q = Rotation.from_matrix(T[..., :3, :3]).as_quat()  # x y z w
    q = np.where(q[..., 3:] < 0, -q, q)
    e = np.concatenate([T[..., :3, 3], q[..., :3]], axis=-1)
    information = np.asarray(information, dtype=float)
    return np.einsum("...i,...ij,...j->...", e, information, e) / information[..., 0, 0]


def information_rmse(estimate: np.ndarray, truth: np.ndarray, information: np.ndarray) -> np.ndarray:
    """The approximate RMSE in metres, sqrt(`information_error`), that 3DMatch compares with 0.2 m."""
    return np.sqrt(information_error(estimate, truth, information))


def information_matrix(points: np.ndarray) -> np.ndarray:
    """Info = sum_p G_p^T G_p, G_p = [I | -2 [p]x], for the error vector (t, q_xyz) of `information_error`.

    A small residual motion (R, t) moves p by t + (R - I) p = t + 2 q_xyz x p to first order (R = I + 2 [q_xyz]x
    + O(q^2) for w near 1), which is G_p e: the mean of its square over the points is e^T Info e / N, and
    Info[0,0] = N. `points` are the source's overlap points in the source's frame, where the residual
    inv(truth) @ estimate acts. (Built for the rotation vector w instead of q_xyz, as R = I + [w]x, the rotation
    columns lose the factor 2 and the form weighs rotation a quarter as much: docs/design.md.)
    """
    p = np.asarray(points, dtype=float)
    G = np.zeros((len(p), 3, 6))
    G[:, :, :3] = np.eye(3)
    x, y, z = p.T
    # -2 [p]x: the cross-product matrix of p, negated and doubled.
    G[:, 0, 4], G[:, 0, 5] = 2 * z, -2 * y
    G[:, 1, 3], G[:, 1, 5] = -2 * z, 2 * x
    G[:, 2, 3], G[:, 2, 4] = 2 * y, -2 * x
    return np.einsum("nki,nkj->ij", G, G)


def information_recall(estimates, truths, informations, threshold_m: float = INFORMATION_THRESHOLD_M) -> Recall:
    """The fraction of pairs whose `information_error` is at most threshold_m^2 (evaluate.m's `p <= err2`, and
    GeoTransformer's `error <= positive_threshold ** 2`). 3DMatch's own recall divides by its count of ground-truth
    pairs of non-consecutive fragments; here the denominator is the pairs given."""
    T_est, T_gt = _pairs(estimates, truths)
    informations = np.asarray(informations, dtype=float).reshape(-1, 6, 6)
    if len(informations) != len(T_gt):
        raise InvalidPoseError(f"{len(informations)} information matrices for {len(T_gt)} pairs: give one per pair")
    squared = information_error(T_est, T_gt, informations)
    registered = squared <= threshold_m**2
    return Recall(float(registered.mean()), registered, {"information_rmse": np.sqrt(squared)})
