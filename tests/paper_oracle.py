"""A literal, loop-by-loop transcription of the DQ algorithm (Walker, Shao & Volz 1991, Steps 1-4).

Deliberately naive and independent of the `estimators` package: its own Q, W and K, one 4x4 product per
feature, raw coordinates (no change of origin), the paper's half-scaled position quaternions. It is the test
oracle for the `dq` plugin.
"""

import numpy as np


def K(v):  # eq. 5
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def Q(q):  # eq. 15
    out = np.zeros((4, 4))
    out[:3, :3] = q[3] * np.eye(3) + K(q[:3])
    out[:3, 3] = q[:3]
    out[3, :3] = -q[:3]
    out[3, 3] = q[3]
    return out


def W(q):  # eq. 16
    out = np.zeros((4, 4))
    out[:3, :3] = q[3] * np.eye(3) - K(q[:3])
    out[:3, 3] = q[:3]
    out[3, :3] = -q[:3]
    out[3, 3] = q[3]
    return out


def position_quaternion(p):  # eq. 26
    return 0.5 * np.array([p[0], p[1], p[2], 0.0])


def direction_quaternion(n):  # eq. 27
    return np.array([n[0], n[1], n[2], 0.0])


def dq_paper(
    model_points,
    measured_points,
    model_directions=(),
    measured_directions=(),
    point_weights=None,
    direction_weights=None,
):
    """Returns (T, A, lambda_1, constant) for one problem; weights b map to beta = 4 b (docs/design.md, Sec. 5)."""
    n_points, k = len(model_points), len(model_directions)  # the paper's l and k
    beta = 4 * (np.ones(n_points) if point_weights is None else np.asarray(point_weights, float))
    alpha = np.ones(k) if direction_weights is None else np.asarray(direction_weights, float)
    C1, C2, C3 = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))
    constant = 0.0
    for i in range(k):  # eq. 35, direction part; eq. 38
        n_meas, n_model = direction_quaternion(measured_directions[i]), direction_quaternion(model_directions[i])
        C1 += -2 * alpha[i] * Q(n_meas).T @ W(n_model)
        constant += 2 * alpha[i]
    for i in range(n_points):  # eqs. 35-38, point parts
        p_meas, p_model = position_quaternion(measured_points[i]), position_quaternion(model_points[i])
        C1 += -2 * beta[i] * Q(p_meas).T @ W(p_model)
        C2 += beta[i] * np.eye(4)
        C3 += 2 * beta[i] * (W(p_model) - Q(p_meas))
        constant += beta[i] * (p_model @ p_model + p_meas @ p_meas)
    A = 0.5 * (C3.T @ np.linalg.inv(C2 + C2.T) @ C3 - C1 - C1.T)  # eq. 47
    eigenvalues, eigenvectors = np.linalg.eigh(A)
    r = eigenvectors[:, np.argmax(eigenvalues)]  # eqs. 46, 50
    s = -np.linalg.inv(C2 + C2.T) @ C3 @ r  # eq. 45
    T = np.eye(4)
    T[:3, :3] = (W(r).T @ Q(r))[:3, :3]  # eq. 18
    T[:3, 3] = 2 * (W(r).T @ s)[:3]  # eqs. 19-20
    return T, A, eigenvalues.max(), constant
