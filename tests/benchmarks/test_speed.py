"""Speed of every built-in estimator beside its peers, measured in one run (`make bench`).

Each benchmark records what it timed in `extra_info` (scenario, size, subject, problems per call), from
which `rigidbench bench-report` writes per-problem times and the ratios the performance targets name.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from copies import copy_packages
from scipy.spatial.transform import Rotation

from rigidbench import estimators
from rigidbench.estimators import backend
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations
from rigidbench.experiments import benchmarks
from rigidbench.experiments.benchmarks import Subject

BUILT_INS = list(benchmarks.built_ins())
SINGLE_SIZES = [3, 30, 1_000, 100_000, 1_000_000]
NUMPY_PATH_SIZES = [30, 1_000, 1_000_000]
BATCH = 10_000
BATCH_SIZES = [5, 30]
OPEN3D_BATCH_SAMPLE = 1_000  # open3d is called once per problem; timing 1,000 of them gives the per-problem cost


def _problem(n: int, batch: tuple[int, ...] = (), seed: int = 0):
    rng = np.random.default_rng(seed)
    model = rng.uniform(-1, 1, (*batch, n, 3))
    T = homogeneous(random_rotations(rng, batch), rng.uniform(-1, 1, (*batch, 3)))
    return model, apply(T, model) + 0.01 * rng.standard_normal(model.shape)


def _record(benchmark, scenario: str, n: int, subject: str, problems: int = 1) -> None:
    benchmark.extra_info.update(scenario=scenario, n=n, subject=subject, problems=problems)


def _open3d_inputs(model, measured):
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(model))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(measured))
    pairs = o3d.utility.Vector2iVector(np.repeat(np.arange(len(model), dtype=np.int32)[:, None], 2, axis=1))
    return source, target, pairs


POINT_TO_POINT = o3d.pipelines.registration.TransformationEstimationPointToPoint()


def plain_svd_fit(model, measured):
    """The reference of the single-problem target: centre, H = A.T @ B, SVD, reflection fix."""
    a, b = model - model.mean(0), measured - measured.mean(0)
    U, _, Vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, measured.mean(0) - R @ model.mean(0)


def scipy_kabsch(model, measured):
    c0, c = model.mean(0), measured.mean(0)
    rotation, _ = Rotation.align_vectors(measured - c, model - c0)
    return rotation.as_matrix(), c - rotation.apply(c0)


@pytest.mark.parametrize("n", SINGLE_SIZES)
@pytest.mark.parametrize("name", BUILT_INS)
def test_single_estimator(benchmark, name, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, name)
    T = benchmark(estimators.get(name).estimate, model, measured)
    assert T.shape == (4, 4)


@pytest.mark.parametrize("n", NUMPY_PATH_SIZES)
@pytest.mark.parametrize("name", BUILT_INS)
def test_single_estimator_numpy_path(benchmark, name, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, Subject.numpy_path(name))
    with backend.use("numpy"):
        T = benchmark(estimators.get(name).estimate, model, measured)
    assert T.shape == (4, 4)


@pytest.mark.parametrize("n", SINGLE_SIZES)
def test_single_open3d(benchmark, n):
    model, measured = _problem(n)
    inputs = _open3d_inputs(model, measured)
    _record(benchmark, "single", n, Subject.OPEN3D)
    T = benchmark(POINT_TO_POINT.compute_transformation, *inputs)
    assert np.asarray(T).shape == (4, 4)


@pytest.mark.parametrize("n", SINGLE_SIZES)
def test_single_open3d_with_conversion(benchmark, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, Subject.OPEN3D_CONVERSION)
    T = benchmark(lambda: POINT_TO_POINT.compute_transformation(*_open3d_inputs(model, measured)))
    assert np.asarray(T).shape == (4, 4)


@pytest.mark.parametrize("n", SINGLE_SIZES)
def test_single_scipy_align_vectors(benchmark, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, Subject.SCIPY)
    R, _ = benchmark(scipy_kabsch, model, measured)
    assert R.shape == (3, 3)


@pytest.mark.parametrize("n", SINGLE_SIZES)
def test_single_plain_numpy_svd(benchmark, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, Subject.NUMPY_SVD)
    R, _ = benchmark(plain_svd_fit, model, measured)
    assert R.shape == (3, 3)


@pytest.mark.parametrize("n", SINGLE_SIZES)
def test_single_cross_covariance(benchmark, n):
    model, measured = _problem(n)
    _record(benchmark, "single", n, Subject.MATMUL)
    H = benchmark(lambda: model.T @ measured)
    assert H.shape == (3, 3)


@pytest.mark.parametrize("n", BATCH_SIZES)
@pytest.mark.parametrize("name", BUILT_INS)
def test_batch_estimator(benchmark, name, n):
    model, measured = _problem(n, (BATCH,))
    _record(benchmark, "batch", n, name, BATCH)
    T = benchmark(estimators.get(name).estimate, model, measured)
    assert T.shape == (BATCH, 4, 4)


@pytest.mark.parametrize("name", BUILT_INS)
def test_batch_estimator_numpy_path(benchmark, name):
    model, measured = _problem(30, (BATCH,))
    _record(benchmark, "batch", 30, Subject.numpy_path(name), BATCH)
    with backend.use("numpy"):
        T = benchmark(estimators.get(name).estimate, model, measured)
    assert T.shape == (BATCH, 4, 4)


@pytest.mark.parametrize("n", BATCH_SIZES)
def test_batch_cross_covariance(benchmark, n):
    model, measured = _problem(n, (BATCH,))
    _record(benchmark, "batch", n, Subject.BATCHED_MATMUL, BATCH)
    H = benchmark(lambda: np.swapaxes(model, -1, -2) @ measured)
    assert H.shape == (BATCH, 3, 3)


@pytest.mark.parametrize("n", BATCH_SIZES)
def test_batch_open3d_per_problem(benchmark, n):
    model, measured = _problem(n, (OPEN3D_BATCH_SAMPLE,))
    inputs = [_open3d_inputs(model[i], measured[i]) for i in range(OPEN3D_BATCH_SAMPLE)]
    _record(benchmark, "batch", n, Subject.OPEN3D_PER_PROBLEM, OPEN3D_BATCH_SAMPLE)
    results = benchmark(lambda: [POINT_TO_POINT.compute_transformation(*args) for args in inputs])
    assert len(results) == OPEN3D_BATCH_SAMPLE


@pytest.mark.parametrize("n", BATCH_SIZES)
def test_batch_open3d_with_conversion(benchmark, n):
    model, measured = _problem(n, (OPEN3D_BATCH_SAMPLE,))
    _record(benchmark, "batch", n, Subject.OPEN3D_CONVERSION_PER_PROBLEM, OPEN3D_BATCH_SAMPLE)

    def fit_all():
        return [
            POINT_TO_POINT.compute_transformation(*_open3d_inputs(model[i], measured[i]))
            for i in range(OPEN3D_BATCH_SAMPLE)
        ]

    assert len(benchmark(fit_all)) == OPEN3D_BATCH_SAMPLE


FIRST_CALL = """
import time
start = time.perf_counter()
import numpy as np
from rigidbench import estimators
imported = time.perf_counter()
estimators.get("dq").estimate(np.eye(3), np.eye(3) + 1.0)
print(imported - start, time.perf_counter() - imported)
"""


ROOT = Path(__file__).resolve().parents[2]
BASELINE = os.environ.get("RIGIDBENCH_COMPILE_BASELINE")
"""A commit whose kernels are compiled in the same run, for the compile time's ratio (`make bench
RIGIDBENCH_COMPILE_BASELINE=<commit>`)."""


def _compile_seconds(cache: Path, code: Path | None = None) -> float:
    """Wall time of compiling every kernel into the empty `cache`: this tree's code, or the checkout `code`'s (laid out
    as installed if it has the rigidbench namespace, else on the path as it is)."""
    environment = {**os.environ, "RIGIDBENCH_CACHE_DIR": str(cache)}
    module = "rigidbench.estimators.compiled"
    if code is not None and (code / "rigidbench").is_dir():
        environment["PYTHONPATH"] = str(copy_packages(cache.with_name(f"{cache.name}-code"), code).parent)
    elif code is not None:
        environment["PYTHONPATH"], module = str(code), "estimators.compiled"
    start = time.perf_counter()
    output = subprocess.run(
        [sys.executable, "-m", module], env=environment, capture_output=True, text=True, check=True, cwd=code or ROOT
    ).stdout
    assert "compiled kernels ready" in output and "(compiled;" in output
    return time.perf_counter() - start


def test_cold_start(benchmark, tmp_path):
    """The one-time compile into an empty kernel cache, then a fresh process that finds the cache: its import of
    the estimators and its first call, which loads the kernels (the rest of the suite runs on a warm cache). With a
    baseline commit, its compile and this tree's alternate, twice each."""
    environment = {**os.environ, "RIGIDBENCH_CACHE_DIR": str(tmp_path / "cache")}
    benchmark.pedantic(_compile_seconds, (tmp_path / "cache",), rounds=1, iterations=1)
    if BASELINE:
        baseline = tmp_path / "baseline"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(baseline), BASELINE], cwd=ROOT, check=True, capture_output=True
        )
        try:
            times = {"baseline": [], "current": []}
            for round_ in range(2):
                times["baseline"].append(_compile_seconds(tmp_path / f"baseline-cache-{round_}", baseline))
                times["current"].append(_compile_seconds(tmp_path / f"current-cache-{round_}"))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(baseline)], cwd=ROOT, check=True)
        commit = subprocess.run(
            ["git", "rev-parse", "--short", BASELINE], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        benchmark.extra_info.update(
            baseline_commit=commit, baseline_compile_s=times["baseline"], current_compile_s=times["current"]
        )
    runs = [
        subprocess.run(
            [sys.executable, "-c", FIRST_CALL], env=environment, capture_output=True, text=True, check=True
        ).stdout.split()
        for _ in range(5)
    ]
    import_s, first_call_s = np.median(np.array(runs, dtype=float), axis=0)
    _record(benchmark, "cold", 0, Subject.COLD_START)
    benchmark.extra_info.update(import_s=float(import_s), first_call_s=float(first_call_s))
