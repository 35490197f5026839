"""The ICP front-ends: every estimator in each of them, real pairs, global registration, and bad input."""

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import InvalidInputError
from rigidbench.estimators.geometry import apply, homogeneous, pose_errors, rotation_about
from rigidbench.estimators.registry import bundled_names
from rigidbench.experiments import datasets, frontends
from rigidbench.experiments.config import load
from rigidbench.experiments.frontends import CorrespondenceError
from rigidbench.experiments.kinds.registration import VARIANTS, RegistrationStudy
from rigidbench.experiments.kinds.registration.run import _frontend_options, perturbed_start, synthetic_pair

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small_pair():
    """Two synthetic partial views of the Feeder, 3,000 points each, and a start 10 degrees off."""
    path = ROOT / "experiments" / "configs" / "icp_synthetic.toml"
    experiment = load(path, overrides={"registration": {"synthetic_points": 3000}})
    pair = synthetic_pair(experiment)
    return pair, perturbed_start(experiment, pair, 0)


def _errors(T, truth):
    rotation, translation = pose_errors(T, truth)
    return float(rotation), float(translation)


def test_front_end_names():
    assert {"kdtree", "open3d", "kiss-icp"} <= set(frontends.names())
    with pytest.raises(KeyError, match="available: kdtree"):
        frontends.make("nope")


@pytest.mark.parametrize("frontend", ["kdtree", "open3d", "kiss-icp"])
@pytest.mark.parametrize("estimator", bundled_names())
def test_every_estimator_in_every_front_end(small_pair, frontend, estimator):
    pair, start = small_pair
    result = frontends.align(pair.source, pair.target, estimator=estimator, frontend=frontend, init=start, voxel=8.0)
    rotation, translation = _errors(result.transform, pair.T_target_source)
    assert rotation < 1.0 and translation < 3.0, (rotation, translation)  # 3,000 noisy points on a 322-unit part
    assert result.iterations == len(result.history) > 0
    assert result.history[0].pairs > 100


def test_normals_give_direction_pairs_to_estimators_that_take_them(small_pair):
    pair, start = small_pair
    with_directions = frontends.align(pair.source, pair.target, estimator="dq", init=start, voxel=8.0, normals=True)
    points_only = frontends.align(
        pair.source, pair.target, estimator="open3d-umeyama", init=start, voxel=8.0, normals=True
    )
    assert with_directions.ignored == () and points_only.ignored == ("directions",)
    assert _errors(with_directions.transform, pair.T_target_source)[0] < 1.0
    assert np.abs(with_directions.transform - points_only.transform).max() > 1e-6  # the normals changed the answer


def test_kiss_icp_front_end_matches_kiss_icp_own_registration(small_pair):
    from rigidbench.experiments.frontends.kiss import kiss_icp_own

    pair, start = small_pair
    ours = frontends.align(
        pair.source, pair.target, estimator="dq", frontend="kiss-icp", init=start, voxel=8.0, max_iterations=200
    )
    theirs = kiss_icp_own(pair.source, pair.target, start, voxel=8.0)
    assert _errors(ours.transform, theirs)[0] < 0.02
    unweighted = frontends.align(
        pair.source, pair.target, estimator="open3d-umeyama", frontend="kiss-icp", init=start, voxel=8.0
    )
    assert unweighted.ignored == ("weights",)


def test_ransac_recovers_a_motion_from_matches_with_outliers(rng):
    from rigidbench.experiments.frontends.open3d_frontend import ransac

    source = rng.uniform(-1, 1, (300, 3))
    T = homogeneous(rotation_about([1, 2, 3], 1.0), [0.5, -0.2, 0.3])
    target = apply(T, source) + 0.001 * rng.standard_normal(source.shape)
    target[:150] = rng.uniform(-1, 1, (150, 3))  # half the matches are wrong
    found = ransac(estimators.get("dq"), source, target, rng, rounds=5, batch=500, inlier_distance=0.01)
    assert _errors(found, T)[0] < 0.05


def test_ransac_never_feeds_a_degenerate_sample_to_the_estimator(rng):
    from rigidbench.experiments.frontends.open3d_frontend import _plausible

    a = rng.uniform(-1, 1, (1000, 3, 3))
    a[:500, 2] = (a[:500, 0] + a[:500, 1]) / 2  # collinear triples
    plausible = _plausible(a, a)
    assert not plausible[:500].any() and plausible[500:].mean() > 0.5
    estimators.get("dq").estimate(a[plausible], a[plausible])  # no DegenerateInputError


# --- bad input --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("frontend", ["kdtree", "open3d", "kiss-icp"])
def test_empty_cloud(frontend, small_pair):
    pair, _ = small_pair
    with pytest.raises(InvalidInputError, match="source cloud is empty"):
        frontends.align(np.zeros((0, 3)), pair.target, frontend=frontend)


@pytest.mark.parametrize("frontend", ["kdtree", "open3d", "kiss-icp"])
def test_cloud_with_nan_points(frontend, small_pair):
    pair, _ = small_pair
    target = pair.target.copy()
    target[7] = np.nan
    with pytest.raises(InvalidInputError, match="target cloud has 1 points with NaN"):
        frontends.align(pair.source, target, frontend=frontend)


@pytest.mark.parametrize("frontend", ["kdtree", "open3d", "kiss-icp"])
def test_no_pairs_within_the_gate(frontend, small_pair):
    pair, _ = small_pair
    far = homogeneous(np.eye(3), [1e4, 0, 0])
    options = {} if frontend == "kiss-icp" else {"gate": 1.0}
    with pytest.raises(CorrespondenceError, match="no source point lies within"):
        frontends.align(pair.source, pair.target, frontend=frontend, init=far, **options)


def test_too_few_pairs():
    source = np.array([[0.0, 0, 0], [1, 0, 0]])
    with pytest.raises(CorrespondenceError, match="found 2 pair"):
        frontends.align(source, source + 0.01)


def test_collinear_pairs_are_a_degenerate_error_not_a_pose():
    line = np.linspace(0, 1, 50)[:, None] * [1.0, 0, 0]
    with pytest.raises(estimators.DegenerateInputError):
        frontends.align(line, line + 0.001)


def test_large_clouds_run_without_dense_matrices(rng):
    from rigidbench.experiments.models import feeder

    points, _ = feeder().sample_surface(rng, 150_000)
    T = homogeneous(rotation_about([0, 0, 1], 0.02), [1.0, 0, 0])
    result = frontends.align(points, apply(T, points), estimator="dq", max_iterations=3)
    assert result.iterations == 3 and result.history[0].pairs > 100_000


# --- real pairs -------------------------------------------------------------------------------------------


def _real(loader):
    try:
        return loader(datasets.data_dir())
    except datasets.MissingDataError as error:
        pytest.skip(str(error))


POINT_TO_POINT = [n for n in bundled_names()]


@pytest.mark.parametrize("estimator", POINT_TO_POINT)
def test_bunny_pair_from_a_perturbed_start(estimator):
    pair = _real(lambda root: datasets.bunny_pair(root, "bun000", "bun045"))
    rng = np.random.default_rng(0)
    centroid = pair.source.mean(axis=0)
    R = rotation_about(rng.standard_normal(3), np.radians(10))
    shift = rng.standard_normal(3)
    start = pair.T_target_source @ homogeneous(R, centroid - R @ centroid + 0.01 * shift / np.linalg.norm(shift))
    result = frontends.align(
        pair.source, pair.target, estimator=estimator, frontend="kdtree", init=start, voxel=0.002, max_iterations=200
    )
    rotation, translation = _errors(result.transform, pair.T_target_source)
    assert rotation < 1.0 and translation < 0.002, (rotation, translation)


def test_global_registration_recovers_the_3dmatch_pair():
    pair = _real(datasets.threedmatch_pair)
    result = frontends.align(
        pair.source,
        pair.target,
        estimator="dq",
        frontend="open3d",
        global_registration=True,
        voxel=0.025,
        feature_voxel=0.025,
        seed=6,
        max_iterations=200,
    )
    rotation, translation = _errors(result.transform, pair.T_target_source)
    assert rotation < 15 and translation < 0.3, (rotation, translation)
    assert _errors(np.eye(4), pair.T_target_source)[0] > 15  # the identity start was outside the thresholds


def test_registration_experiment_records_runs_history_and_failures(tmp_path, monkeypatch):
    import pandas as pd

    from rigidbench.experiments import runner
    from rigidbench.experiments.kinds.registration import run as registration

    overrides = {
        "estimators": ["dq", "open3d-umeyama"],
        "registration": {"synthetic_points": 2000, "frontends": ["kdtree", "kiss-icp", "kiss-icp-own"], "voxel": 8.0},
    }
    experiment = load(ROOT / "experiments" / "configs" / "icp_synthetic.toml", overrides=overrides)
    real_align = frontends.align

    def failing_for_open3d(*args, estimator, frontend, **kwargs):
        if estimator == "open3d-umeyama" and frontend == "kdtree":
            raise CorrespondenceError("no pairs (injected)")
        return real_align(*args, estimator=estimator, frontend=frontend, **kwargs)

    monkeypatch.setattr(registration.frontends, "align", failing_for_open3d)
    runner.run(experiment, tmp_path)
    runs = pd.read_csv(tmp_path / "icp_synthetic.csv")
    assert len(runs) == 2 * 2 + 1  # estimators x front-ends, and kiss-icp's own registration
    failed = runs[runs.status != "ok"]
    assert list(failed.estimator) == ["open3d-umeyama"] and failed.status.iloc[0] == "CorrespondenceError"
    assert not failed.success.iloc[0] and failed.rotation_error_deg.isna().all()
    assert runs[runs.status == "ok"].success.all()
    history = pd.read_csv(tmp_path / "icp_synthetic_history.csv")
    first = history[(history.frontend == "kdtree") & (history.estimator == "dq")]
    assert first.iteration.iloc[0] == 0 and first.rotation_error_deg.iloc[0] > 5  # starts 10 degrees off
    assert first.rotation_error_deg.iloc[-1] < 1
    from rigidbench.experiments.report import write_report

    write_report(tmp_path, tmp_path / "paper")  # the figure comes from the result files
    assert (tmp_path / "paper" / "icp_synthetic.svg").is_file()


# --- bad start poses, loop settings and options ----------------------------------------------------------------

FRONT_ENDS = ["kdtree", "open3d", "kiss-icp"]
ROTATION = rotation_about([1, 2, 3], 0.3)


def _pose(R=ROTATION, t=(0.1, 0.2, 0.3), bottom=(0, 0, 0, 1)) -> np.ndarray:
    T = homogeneous(np.asarray(R, dtype=float), t)
    T[3] = bottom
    return T


def _nan_pose() -> np.ndarray:
    T = _pose()
    T[1, 2] = np.nan
    return T


BAD_INITS = {
    "nan": (_nan_pose(), r"init has NaN or infinite entries at \[\[1, 2\]\]"),
    "infinite translation": (_pose(t=(np.inf, 0, 0)), "NaN or infinite"),
    "wrong shape": (np.eye(3), r"init must be a 4x4 homogeneous transform; got shape \(3, 3\)"),
    "batch": (np.stack([np.eye(4)] * 2), r"got shape \(2, 4, 4\)"),
    "not numbers": ([["a"] * 4] * 4, "init must be a 4x4 array of numbers"),
    "singular": (_pose(R=np.diag([1.0, 1.0, 0.0])), r"rotation block is singular \(rank 2\)"),
    "zero": (_pose(R=np.zeros((3, 3))), r"singular \(rank 0\)"),
    "reflection": (_pose(R=ROTATION @ np.diag([1.0, 1.0, -1.0])), "determinant -1: a reflection"),
    "scaled": (_pose(R=1.01 * ROTATION), r"init is not rigid: R\^T R differs from the identity by 0.02"),
    "six digits": (_pose(R=np.round(ROTATION, 6)), "not rigid.*too few digits.*nearest_rigid"),
    "bottom row": (_pose(bottom=(0, 0, 0, 2)), r"bottom row \(0, 0, 0, 1\) exactly; got \[0.0, 0.0, 0.0, 2.0\]"),
    "projective": (_pose(bottom=(1e-3, 0, 0, 1)), "bottom row"),
}


@pytest.mark.parametrize("frontend", FRONT_ENDS)
@pytest.mark.parametrize("case", list(BAD_INITS))
def test_bad_init_is_refused_before_any_work(small_pair, frontend, case):
    pair, _ = small_pair
    init, match = BAD_INITS[case]
    with pytest.raises(InvalidInputError, match=match):
        frontends.align(pair.source, pair.target, frontend=frontend, init=init, voxel=8.0)


def test_init_with_only_rounding_error_is_accepted():
    from rigidbench.experiments.frontends.base import check_pose

    rng = np.random.default_rng(3)
    R = np.eye(3)
    for _ in range(10_000):
        R = R @ rotation_about(rng.standard_normal(3), 0.5)
    deviation = np.abs(R.T @ R - np.eye(3)).max()
    assert 1e-15 < deviation < 1e-11  # 10,000 compositions: rounding, far below the tolerance
    np.testing.assert_array_equal(check_pose(homogeneous(R, [1, 2, 3])), homogeneous(R, [1, 2, 3]))


@pytest.mark.parametrize("max_iterations", [0, -1, 2.5, True, "10"])
def test_max_iterations_must_be_a_positive_integer(small_pair, max_iterations):
    pair, start = small_pair
    with pytest.raises(InvalidInputError, match="ICP: max_iterations must be an integer >= 1; got"):
        frontends.align(pair.source, pair.target, init=start, max_iterations=max_iterations)


@pytest.mark.parametrize("tolerance", [0, -1e-5, np.nan, np.inf, "1e-5", None])
def test_tolerance_must_be_finite_and_positive(small_pair, tolerance):
    pair, start = small_pair
    with pytest.raises(InvalidInputError, match="ICP: tolerance must be a finite number > 0; got"):
        frontends.align(pair.source, pair.target, init=start, tolerance=tolerance)


BAD_OPTIONS = [
    ("kdtree", "gate", 0.0, "a finite number > 0 or None"),
    ("kdtree", "gate", -1.0, "a finite number > 0 or None"),
    ("kdtree", "min_gate", np.inf, "a finite number > 0 or None"),
    ("kdtree", "voxel", np.nan, "a finite number > 0 or None"),
    ("kdtree", "shrink", 1.0, "a finite number > 1 or None"),
    ("kdtree", "shrink", 0, "a finite number > 1 or None"),
    ("kdtree", "trim", 1.0, r"a fraction in \[0, 1\); got 1.0"),
    ("kdtree", "trim", -0.1, r"a fraction in \[0, 1\)"),
    ("kdtree", "neighbours", 2, "an integer >= 3; got 2"),
    ("kdtree", "neighbours", 12.0, "an integer >= 3; got 12.0"),
    ("kdtree", "normals", "yes", "True or False"),
    ("kdtree", "seed", -1, "an integer >= 0"),
    ("open3d", "gate", "1", "a finite number > 0 or None; got '1'"),
    ("open3d", "shrink", 0.5, "a finite number > 1 or None"),
    ("open3d", "feature_voxel", -0.02, "a finite number > 0 or None"),
    ("open3d", "inlier_distance", np.nan, "a finite number > 0 or None"),
    ("open3d", "ransac_rounds", 0, "an integer >= 1; got 0"),
    ("open3d", "ransac_batch", 1.5, "an integer >= 1; got 1.5"),
    ("open3d", "global_registration", 1, "True or False; got 1"),
    ("open3d", "seed", 0.5, "an integer >= 0"),
    ("kiss-icp", "voxel", -1.0, "a finite number > 0 or None"),
    ("kiss-icp", "max_points_per_voxel", 0, "an integer >= 1; got 0"),
    ("kiss-icp", "max_points_per_voxel", True, "an integer >= 1; got True"),
    ("kiss-icp", "initial_threshold", 0.0, "a finite number > 0 or None"),
]


@pytest.mark.parametrize(("frontend", "option", "value", "expected"), BAD_OPTIONS)
def test_bad_option_names_the_front_end_and_the_option(frontend, option, value, expected):
    with pytest.raises(InvalidInputError, match=f"^{frontend}: {option} must be {expected}"):
        frontends.make(frontend, **{option: value})


@pytest.mark.parametrize("frontend", FRONT_ENDS)
def test_bad_option_through_align(small_pair, frontend):
    pair, start = small_pair
    with pytest.raises(InvalidInputError, match=f"{frontend}: voxel must be"):
        frontends.align(pair.source, pair.target, frontend=frontend, init=start, voxel=0.0)


@pytest.mark.parametrize("frontend", FRONT_ENDS)
def test_unknown_option_lists_the_front_ends_options(frontend):
    with pytest.raises(TypeError, match=f"front-end '{frontend}' has no option 'gaet'; its options: .*voxel"):
        frontends.make(frontend, voxel=1.0, gaet=1.0)


def test_numpy_numbers_are_valid_options():
    made = frontends.make("open3d", voxel=np.float32(0.5), ransac_rounds=np.int64(5), global_registration=np.True_)
    assert (made.voxel, made.ransac_rounds, made.global_registration) == (0.5, 5, True)


@pytest.mark.parametrize("case", ["nan", "scaled", "reflection"])
def test_kiss_icp_own_refuses_a_bad_init_before_kiss_icp_sees_it(small_pair, case):
    """kiss-icp's Sophus would abort the whole process on a matrix that is not a rotation."""
    from rigidbench.experiments.frontends.kiss import kiss_icp_own

    pair, _ = small_pair
    init, match = BAD_INITS[case]
    with pytest.raises(InvalidInputError, match=match):
        kiss_icp_own(pair.source, pair.target, init, voxel=8.0)
    with pytest.raises(InvalidInputError, match="max_iterations must be an integer >= 1"):
        kiss_icp_own(pair.source, pair.target, np.eye(4), max_iterations=0, voxel=8.0)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_front_end_variant_makes_its_front_end_with_the_study_settings(variant):
    study = RegistrationStudy(voxel=0.01, gate=0.1, feature_voxel=0.02)
    name, options = _frontend_options(study, variant, seed=7)
    made = frontends.make(name, **options)
    assert name in frontends.names() and made.name == name
    assert ("seed" in options) == VARIANTS[variant].seeded and ("gate" in options) == VARIANTS[variant].gated
    assert ("feature_voxel" in options) == VARIANTS[variant].global_start
