"""A kernel cache that cannot corrupt a run (estimators/compiled/cache.py): built whole in a private folder and
published by one rename, shared safely by concurrent processes, rebuilt when broken, never written once published.

Each test runs fresh Python processes on a cache folder of its own, as separate runs and Dask workers do.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rigidbench.estimators.compiled import entry

ROOT = Path(__file__).resolve().parents[1]

# One process's work, as the crashing sequence had it: each process needs other kernels than the one before.
STEPS = {
    "points": "dq.estimate(model, measured)",
    "directions": "estimators.get('faugeras-hebert').estimate(model, measured, model_directions=d, "
    "measured_directions=d @ R.T, point_weights=w)",
    "batch": "estimators.get('arun-svd').estimate(np.stack([model] * 8), np.stack([measured] * 8))",
    "parallel batch": "estimators.get('horn-quaternion').estimate(np.stack([model] * 100), np.stack([measured] * 100))",
}
_SCRIPT = """
import numpy as np
from rigidbench import estimators
from rigidbench.estimators.geometry import random_rotations
rng = np.random.default_rng(5)
R = random_rotations(rng)
model = rng.uniform(-1, 1, (12, 3)); measured = model @ R.T + 1.0
d = np.eye(3); w = rng.uniform(0.5, 2, 12); dq = estimators.get('dq')
T = {step}
print(repr(np.asarray(T).reshape(-1, 16)[0].tolist()))
"""


def _run(cache: Path, step: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "RIGIDBENCH_CACHE_DIR": str(cache), "PYTHONFAULTHANDLER": "1"}
    environment.pop("RIGIDBENCH_BACKEND", None)
    return subprocess.run(
        [sys.executable, "-c", _SCRIPT.format(step=STEPS[step])],
        capture_output=True,
        text=True,
        env=environment,
        cwd=ROOT,
        timeout=900,
    )


def _kernels_folder(cache: Path) -> Path:
    (folder,) = (cache / "kernels").iterdir()
    return folder


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, list[subprocess.CompletedProcess]]:
    """An empty cache that two processes start on at once: each compiles, one publishes."""
    cache = tmp_path_factory.mktemp("kernels")
    environment = {**os.environ, "RIGIDBENCH_CACHE_DIR": str(cache)}
    environment.pop("RIGIDBENCH_BACKEND", None)
    command = [sys.executable, "-c", _SCRIPT.format(step=STEPS["points"])]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    processes = [subprocess.Popen(command, **pipes, env=environment, cwd=ROOT) for _ in range(2)]
    results = []
    for process in processes:
        stdout, stderr = process.communicate(timeout=900)
        results.append(subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr))
    return cache, results


def test_two_processes_sharing_an_empty_cache_both_succeed_with_the_same_answer(built):
    cache, results = built
    assert [r.returncode for r in results] == [0, 0], [r.stderr[-2000:] for r in results]
    assert results[0].stdout == results[1].stdout
    from rigidbench.estimators.compiled import cache as kernel_cache

    assert kernel_cache.complete(_kernels_folder(cache))
    assert not [p.name for p in (cache / "kernels").iterdir() if p.name.startswith(".")], "a private folder is left"


def test_compiling_says_so_on_stderr_without_a_terminal(built):
    _, results = built
    for result in results:
        assert "compiling the estimators' kernels" in result.stderr
        lines = re.findall(r"^rigidbench: compiled kernel (\d) of 4, (\w+), in \d+\.\d s$", result.stderr, re.M)
        assert lines == [(str(number), name) for number, name in enumerate(entry._ENTRY_POINTS, 1)]


def test_the_crashing_sequence_runs_ten_times_in_a_row_and_writes_nothing_into_the_cache(built):
    # Points, then directions, then batches, each in a new process: a kernel compiled lazily in a process that had
    # loaded its callees from the cache crashed the next process that loaded it (SIGSEGV).
    cache, _ = built
    folder = _kernels_folder(cache)
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*")}
    answers = {}
    for _ in range(10):
        for step in STEPS:
            result = _run(cache, step)
            assert result.returncode == 0, f"{step}: exit {result.returncode}\n{result.stderr[-3000:]}"
            assert "compiling" not in result.stderr
            answers.setdefault(step, set()).add(result.stdout)
    assert all(len(outputs) == 1 for outputs in answers.values()), answers
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*")} == before


@pytest.mark.parametrize("damage", ["a truncated kernel", "no manifest"])
def test_a_broken_cache_is_rebuilt_never_loaded(built, tmp_path, damage):
    cache, results = built
    copy = tmp_path / "cache"
    subprocess.run(["cp", "-a", str(cache), str(copy)], check=True)
    folder = _kernels_folder(copy)
    if damage == "a truncated kernel":
        kernel = next(folder.rglob("*.nbc"))
        kernel.write_bytes(kernel.read_bytes()[:1000])
    else:
        (folder / "MANIFEST.json").unlink()
    result = _run(copy, "points")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "compiling the estimators' kernels" in result.stderr
    assert result.stdout == results[0].stdout
    from rigidbench.estimators.compiled import cache as kernel_cache

    assert kernel_cache.complete(_kernels_folder(copy))


def test_the_cache_key_reads_the_shared_thresholds_not_a_methods_code():
    from rigidbench.estimators.compiled import cache as kernel_cache

    # The numbers both paths use live in a leaf module that the key hashes whole; a method's module is the
    # reference (`estimators.agreement`), and an edit to its code changes no kernel.
    read = {path.name for path in kernel_cache.SOURCES}
    assert "thresholds.py" in read and "dualquat.py" in read
    assert not read & {"horn_orthonormal.py", "horn_quaternion.py", "registry.py", "estimator.py"}
