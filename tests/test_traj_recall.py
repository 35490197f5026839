"""RRE, RTE, registration recall and 3DMatch's information criterion: known angles, threshold edges, a direct
computation, and bad input."""

import math

import numpy as np
import pytest

from rigidbench.estimators.geometry import homogeneous, random_rotations, rotation_about
from rigidbench.experiments.trajectories.registration_metrics import (
    PRESETS,
    InvalidPoseError,
    information_error,
    information_matrix,
    information_recall,
    information_rmse,
    registration_recall,
    relative_rotation_error_deg,
    relative_translation_error,
    rotation_angle,
)

QUARTER_TURN = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # exactly 90 degrees: atan2(1, 0)


@pytest.mark.parametrize("angle", [1e-12, 1e-9, 1e-5, 0.5, 2.0, math.pi - 1e-5, math.pi - 1e-9])
def test_the_angle_is_accurate_near_zero_and_near_a_half_turn(angle):
    R = rotation_about([0.3, -1.0, 0.4], angle)
    assert abs(rotation_angle(R) - angle) <= 4e-16 * max(angle, 1)
    if angle in (1e-9, math.pi - 1e-9):
        # The arccos of the trace term alone, as GeoTransformer and the KITTI devkit write it, loses them.
        arccos = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
        assert abs(arccos - angle) > 1e-10


def test_rre_is_the_angle_between_the_rotations_and_rte_the_distance(rng):
    R_gt = random_rotations(rng, (5,))
    angles = np.array([0.0, 1e-7, 0.1, 1.0, 3.0])
    R_est = R_gt @ np.stack([rotation_about(rng.normal(size=3), a) for a in angles])
    np.testing.assert_allclose(relative_rotation_error_deg(R_est, R_gt), np.degrees(angles), rtol=1e-9, atol=1e-12)
    # The same angle either way round: R_gt^T R_est and R_est^T R_gt are inverses.
    np.testing.assert_allclose(relative_rotation_error_deg(R_gt, R_est), relative_rotation_error_deg(R_est, R_gt))
    assert relative_translation_error([1.0, 2, 3], [1.0, 2, 7]) == 4.0


def _pair(rotation: np.ndarray, translation: float) -> tuple[np.ndarray, np.ndarray]:
    truth = homogeneous(rotation_about([1, 2, 3], 0.7), [5.0, -1, 2])
    estimate = truth.copy()
    estimate[:3, :3] = truth[:3, :3] @ rotation
    estimate[:3, 3] += [translation, 0, 0]
    return estimate, truth


def test_recall_on_a_hand_built_set():
    pairs = [
        _pair(rotation_about([0, 0, 1], math.radians(1)), 0.1),  # registered under both presets
        _pair(rotation_about([1, 0, 0], math.radians(14)), 0.25),  # 3DMatch only
        _pair(rotation_about([0, 1, 0], math.radians(4)), 1.5),  # KITTI only
        _pair(rotation_about([0, 1, 1], math.radians(20)), 0.1),  # neither
    ]
    estimates, truths = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
    threedmatch = registration_recall(estimates, truths, preset="3dmatch")
    assert threedmatch.recall == 0.5 and threedmatch.registered.tolist() == [True, True, False, False]
    np.testing.assert_allclose(threedmatch.errors["rre_deg"], [1, 14, 4, 20], rtol=1e-12)
    np.testing.assert_allclose(threedmatch.errors["rte"], [0.1, 0.25, 1.5, 0.1], rtol=1e-12)
    kitti = registration_recall(estimates, truths, preset="kitti")
    assert kitti.recall == 0.5 and kitti.registered.tolist() == [True, False, True, False]
    assert (PRESETS["3dmatch"].rotation_deg, PRESETS["3dmatch"].translation_m) == (15.0, 0.3)
    assert (PRESETS["kitti"].rotation_deg, PRESETS["kitti"].translation_m) == (5.0, 2.0)


def test_a_pair_on_a_threshold_is_not_registered():
    # GeoTransformer's eval.py: `rre < rre_threshold and rte < rte_threshold`, strictly.
    estimate = homogeneous(QUARTER_TURN, [0.5, 0, 0])
    assert relative_rotation_error_deg(QUARTER_TURN, np.eye(3)) == 90.0
    assert not registration_recall(estimate, np.eye(4), preset=(90.0, 1.0)).registered[0]
    assert not registration_recall(estimate, np.eye(4), preset=(91.0, 0.5)).registered[0]
    assert registration_recall(estimate, np.eye(4), preset=(91.0, 0.51)).recall == 1.0


def _choi_error(estimate, truth, information):
    """3DMatch's evaluate.m, mrComputeTransformationError and its dcm2quat, written out."""
    trans = np.linalg.inv(truth) @ estimate
    R = trans[:3, :3]
    q0 = 0.5 * math.sqrt(1 + R[0, 0] + R[1, 1] + R[2, 2])
    q = [-(R[2, 1] - R[1, 2]) / (4 * q0), -(R[0, 2] - R[2, 0]) / (4 * q0), -(R[1, 0] - R[0, 1]) / (4 * q0)]
    er = np.concatenate([trans[:3, 3], -np.array(q)])
    return er @ information @ er / information[0, 0]


def test_the_information_criterion_equals_3dmatchs_computation(rng):
    for _ in range(20):
        truth = homogeneous(random_rotations(rng), rng.normal(size=3))
        estimate = truth @ homogeneous(rotation_about(rng.normal(size=3), rng.uniform(0, 2.5)), rng.normal(size=3))
        A = rng.normal(size=(6, 6))
        information = A @ A.T + 6 * np.eye(6)
        assert information_error(estimate, truth, information) == pytest.approx(
            _choi_error(estimate, truth, information), rel=1e-12
        )


def test_the_information_rmse_is_the_rmse_of_the_overlap_to_first_order(rng):
    points = rng.uniform(-1, 3, size=(500, 3))
    information = information_matrix(points)
    assert information[0, 0] == len(points)
    truth = homogeneous(random_rotations(rng), rng.normal(size=3))
    residual = homogeneous(rotation_about(rng.normal(size=3), 2e-3), 3e-3 * rng.normal(size=3))
    estimate = truth @ residual
    moved = (estimate[:3, :3] @ points.T).T + estimate[:3, 3] - ((truth[:3, :3] @ points.T).T + truth[:3, 3])
    rmse = math.sqrt(np.mean(np.sum(moved**2, axis=1)))
    assert information_rmse(estimate, truth, information) == pytest.approx(rmse, rel=1e-3)


def test_information_recall_counts_a_pair_on_the_threshold():
    # evaluate.m: `p <= err2`, err2 = 0.2^2; GeoTransformer: `error <= positive_threshold ** 2`.
    truths = np.stack([np.eye(4)] * 3)
    estimates = truths.copy()
    estimates[0, 0, 3], estimates[1, 0, 3], estimates[2, 0, 3] = 0.2, 0.2 + 1e-12, 0.1
    recall = information_recall(estimates, truths, np.stack([np.eye(6)] * 3))
    assert recall.registered.tolist() == [True, False, True] and recall.recall == pytest.approx(2 / 3)
    np.testing.assert_allclose(recall.errors["information_rmse"], [0.2, 0.2 + 1e-12, 0.1], rtol=1e-15)


def test_bad_input_is_refused_with_a_message():
    good = np.stack([np.eye(4)] * 2)
    with pytest.raises(InvalidPoseError, match="3 estimates for 2 ground-truth poses: give one estimate per pair"):
        registration_recall(np.stack([np.eye(4)] * 3), good)
    bad = good.copy()
    bad[1, 2, 2] = np.nan
    with pytest.raises(InvalidPoseError, match="estimate pose 1 is not finite"):
        registration_recall(bad, good)
    bad[1, 2, 2] = 1.2
    with pytest.raises(InvalidPoseError, match="ground truth pose 1: the rotation block is not orthonormal"):
        registration_recall(good, bad)
    with pytest.raises(InvalidPoseError, match="no pairs"):
        registration_recall(np.zeros((0, 4, 4)), np.zeros((0, 4, 4)))
    with pytest.raises(ValueError, match="unknown recall preset 'eth': choose one of 3dmatch, kitti or"):
        registration_recall(good, good, preset="eth")
    with pytest.raises(InvalidPoseError, match="1 information matrices for 2 pairs"):
        information_recall(good, good, np.eye(6))


def test_the_first_bad_pose_is_named():
    poses = np.stack([np.eye(4)] * 5)
    poses[3, :3, :3] *= 1.01
    poses[1, :3, :3] *= 1.5
    poses[4, 3, 0] = 2.0
    with pytest.raises(InvalidPoseError, match=r"estimate pose 4: the bottom row is \[2. 0. 0. 1.\], not 0 0 0 1"):
        registration_recall(poses, np.stack([np.eye(4)] * 5))
    poses[4, 3, 0] = 0.0
    with pytest.raises(
        InvalidPoseError, match=r"estimate pose 1: the rotation block is not orthonormal \(\|R\^T R - I\| = 1.2"
    ):
        registration_recall(poses, np.stack([np.eye(4)] * 5))
