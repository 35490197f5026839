"""Backend selection: per thread (a context variable), and nothing loaded or configured at import."""

import os
import subprocess
import sys
import threading

from rigidbench import estimators
from rigidbench.estimators import backend


def test_a_threads_use_does_not_change_another_threads_backend():
    entered, leave = threading.Event(), threading.Event()
    seen = {}

    def on_numpy():
        with backend.use("numpy"):
            seen["thread"] = backend.current()
            seen["thread kernels"] = backend.kernels()
            entered.set()
            leave.wait(30)
        seen["thread after"] = backend.current()

    with backend.use("compiled"):
        worker = threading.Thread(target=on_numpy)
        worker.start()
        try:
            assert entered.wait(30)
            assert backend.current() == "compiled"  # while the other thread is inside its block
            assert backend.kernels() is not None
        finally:
            leave.set()
            worker.join(30)
    assert seen == {"thread": "numpy", "thread kernels": None, "thread after": backend.current()}


def test_threads_answer_on_the_path_their_own_block_chose(rng):
    model = rng.uniform(-1, 1, (30, 3))
    measured = model + 1.0
    entered, go = threading.Event(), threading.Event()
    counted = {}

    def on_numpy():
        with backend.use("numpy"):
            entered.set()
            go.wait(30)  # the main thread estimates meanwhile, on its own backend
            with backend.counting() as counts:
                for _ in range(20):
                    estimators.get("dq").estimate(model, measured)
        counted["thread"] = counts

    with backend.use("compiled"):
        worker = threading.Thread(target=on_numpy)
        worker.start()
        try:
            assert entered.wait(30)
            with backend.counting() as counts:
                for _ in range(20):
                    estimators.get("dq").estimate(model, measured)
        finally:
            go.set()
            worker.join(60)
        counted["main"] = counts
    assert counted == {"main": {"dq": {"compiled": 20}}, "thread": {"dq": {"reference": 20}}}


def test_importing_the_package_loads_no_kernels_and_configures_nothing():
    code = (
        "import sys\n"
        "from rigidbench import estimators\n"
        "from rigidbench.estimators import backend, compiled\n"
        "from rigidbench.estimators.compiled import entry\n"  # numba itself, but no kernel
        "print('rigidbench.estimators.compiled.driver' in sys.modules, entry.load.cache_info().currsize)\n"
        "import numba\n"
        "print(numba.config.THREADING_LAYER_PRIORITY)\n"
    )
    environment = {**os.environ, "RIGIDBENCH_BACKEND": ""}
    environment.pop("NUMBA_THREADING_LAYER_PRIORITY", None)
    environment.pop("NUMBA_THREADING_LAYER", None)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment)
    lines = result.stdout.splitlines()
    assert lines[:1] == ["False 0"], result.stderr
    assert "'omp', 'workqueue', 'tbb'" not in lines[1], "numba's threading layer was configured at import"
