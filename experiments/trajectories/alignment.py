"""Aligning an estimate to its reference in evo 1.38.1's modes, with any registered estimator as the aligner.

evo's `PosePath3D.align` (evo/core/trajectory.py:237) fits the estimate's positions x to the reference's y by
Umeyama's method (evo/core/geometry.py:33) and applies the fit to every pose; `align_origin` (:287) moves the first
estimated pose onto the first reference pose. The modes, by evo_ape's options (evo/main_ape.py:53):

- `none`: the estimate as it is.
- `se3` (`--align`): T = [R | t] minimising sum ||y_i - (R x_i + t)||^2, applied as T P_i.
- `sim3` (`--align --correct_scale`): also a scale c, applied to the positions first, then [R | t].
- `scale` (`--correct_scale` alone, `correct_only_scale`): only the scale c of the Sim(3) fit.
- `origin` (`--align_origin`): T = Q_0 P_0^-1, applied as T P_i; no fit, so no estimator.

R and t come from the registered estimator named, given the estimate's positions as its model points and the
reference's as the measured ones (measured ~ R model + t). The estimators have no scale yet (a later issue adds
it), so `sim3` and `scale` use Umeyama's scale on top of the estimator's rotation:

    c = tr(R^T Sigma_xy) / sigma_x^2,  t = mu_y - c R mu_x,

with Sigma_xy = (1/n) sum (y_i - mu_y)(x_i - mu_x)^T and sigma_x^2 = (1/n) sum ||x_i - mu_x||^2. With R fixed, the
cost sum ||y_i - mu_y - c R (x_i - mu_x)||^2 is a parabola in c whose minimum is this c; at Umeyama's R = U S V^T
(Sigma_xy = U D V^T) it is tr(V S U^T U D V^T) / sigma_x^2 = tr(D S) / sigma_x^2, Umeyama 1991 eq. (42), evo's
`c` (evo/core/geometry.py:83). The rotation of the Sim(3) fit is that of the SE(3) fit (Umeyama's R does not
depend on c), so the estimator's rotation is the right one for every mode.
"""

from dataclasses import dataclass

import numpy as np

from rigidbench import estimators

from .errors import TrajectoryError
from .io import Trajectory

MODES = ("none", "se3", "sim3", "scale", "origin")
"""The alignment modes, as `--align` names them."""

DEFAULT_ESTIMATOR = "dq"


@dataclass(frozen=True)
class Alignment:
    """What was applied to the estimate: P_i -> T @ diag(c, c, c, 1)-scaled P_i, that is R (c p_i) + t for the
    positions. `estimator` is None where no fit was made (`none`, `origin`); `scale_source` says where c came
    from."""

    mode: str
    rotation: np.ndarray  # (3, 3)
    translation: np.ndarray  # (3,)
    scale: float
    estimator: str | None
    scale_source: str

    @property
    def sim3(self) -> np.ndarray:
        """The 4x4 [c R | t] taking the estimate's positions to the reference's, as evo's
        `alignment_transformation_sim3` (evo/main_ape.py:57)."""
        T = np.eye(4)
        T[:3, :3] = self.scale * self.rotation
        T[:3, 3] = self.translation
        return T

    def as_json(self) -> dict:
        return {
            "mode": self.mode,
            "estimator": self.estimator,
            "scale": self.scale,
            "scale_source": self.scale_source,
            "sim3": self.sim3.tolist(),
        }


def umeyama_scale(model: np.ndarray, measured: np.ndarray, rotation: np.ndarray) -> float:
    """The least-squares scale c of measured ~ c R model + t for the given R: tr(R^T Sigma_xy) / sigma_x^2 (this
    module's docstring; Umeyama 1991, eq. (42) at Umeyama's own R)."""
    x = model - model.mean(axis=0)
    y = measured - measured.mean(axis=0)
    sigma_xy = y.T @ x / len(x)
    return float(np.trace(rotation.T @ sigma_xy) / (np.sum(x * x) / len(x)))


def _apply(poses: np.ndarray, rotation: np.ndarray, translation: np.ndarray, scale: float) -> np.ndarray:
    """Each pose's position scaled by `scale` (evo's `PosePath3D.scale`, trajectory.py:197), then the pose
    left-multiplied by [R | t] (evo's `transform`, :169)."""
    scaled = poses.copy()
    scaled[:, :3, 3] *= scale
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, translation
    return T @ scaled


def align(
    reference: Trajectory, estimate: Trajectory, mode: str, estimator: str = DEFAULT_ESTIMATOR
) -> tuple[Trajectory, Alignment]:
    """The estimate aligned to the paired `reference` in `mode` (this module's docstring), and the Alignment."""
    if mode not in MODES:
        raise TrajectoryError(f"unknown alignment mode {mode!r}; the modes are {', '.join(MODES)}")
    solver = estimators.get(estimator)  # an unknown name is an error in every mode, not only in those that fit
    identity, zero = np.eye(3), np.zeros(3)
    if mode == "none":
        return estimate, Alignment(mode, identity, zero, 1.0, None, "none")
    if mode == "origin":
        # Q_0 P_0^-1 with P_0^-1 = [R^T | -R^T t], as evo's lie.se3_inverse (evo/core/lie_algebra.py:136).
        R0, t0 = estimate.poses[0, :3, :3], estimate.poses[0, :3, 3]
        inverse = np.eye(4)
        inverse[:3, :3], inverse[:3, 3] = R0.T, -R0.T @ t0
        T = reference.poses[0] @ inverse
        return estimate.with_poses(T @ estimate.poses), Alignment(mode, T[:3, :3], T[:3, 3], 1.0, None, "none")
    model, measured = estimate.positions, reference.positions
    try:
        fit = solver.estimate(model, measured)
    except estimators.DegenerateInputError as error:
        raise TrajectoryError(
            f"{estimate.path}: its {len(model)} paired positions do not fix a {mode} alignment ({error}); a "
            "trajectory that stands still or runs along a line has no rotation to fit: use --align origin or none"
        ) from None
    rotation, translation = fit[:3, :3], fit[:3, 3]
    if mode == "se3":
        aligned = _apply(estimate.poses, rotation, translation, 1.0)
        return estimate.with_poses(aligned), Alignment(mode, rotation, translation, 1.0, estimator, "none")
    scale = umeyama_scale(model, measured, rotation)
    source = f"Umeyama's scale on {estimator}'s rotation"
    if mode == "scale":  # evo's correct_only_scale: the Sim(3) fit's scale alone
        aligned = _apply(estimate.poses, identity, zero, scale)
        return estimate.with_poses(aligned), Alignment(mode, identity, zero, scale, estimator, source)
    translation = measured.mean(axis=0) - scale * rotation @ model.mean(axis=0)
    aligned = _apply(estimate.poses, rotation, translation, scale)
    return estimate.with_poses(aligned), Alignment(mode, rotation, translation, scale, estimator, source)
