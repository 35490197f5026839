import numpy as np
import pytest
from hypothesis import settings

from rigidbench.estimators import backend

# Property tests are derandomised so that a CI run is reproducible; `--hypothesis-seed` still works.
settings.register_profile("rigidbench", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("rigidbench")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(params=backend.BACKENDS)
def each_backend(request) -> str:
    """Runs the test once on the compiled path and once on the numpy reference path (`estimators.backend`)."""
    with backend.use(request.param):
        yield request.param


def pytest_ignore_collect(collection_path, config):
    # The speed benchmarks run with `make bench` (pytest --benchmark-only), not with the tests.
    if "benchmarks" in collection_path.parts and not config.getoption("benchmark_only", default=False):
        return True
    return None
