"""Results reproduce on other platforms: a fast subset regenerated under other SIMD dispatch, BLAS kernels and BLAS
threads diffs clean against this process's run, within the tolerances the committed configs declare."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from rigidbench.experiments import runner
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.diff import diff_results

ROOT = Path(__file__).resolve().parents[1]

# The committed configs, shrunk through the loader: their tolerances are the committed ones.
SUBSET = {
    "table3": {"sizes": [5, 30], "trials": {"point_sets": 4, "noise_draws": 5}},
    "noise": {"sizes": [4, 100], "noise_study": {"levels": [0.0, 1e-9, 1e-2], "trials": 20}},
    "degenerate": {"degenerate_study": {"closeness": [1e-2, 1e-6, 1e-10], "trials": 8}},
    "mixed": {"sizes": [3, 5], "mixed_study": {"direction_counts": [3], "direction_weights": [1.0, 1e4], "trials": 40}},
}

RUN_SUBSET = """
import json, sys
from pathlib import Path
from rigidbench.experiments import runner
from rigidbench.experiments.config import CONFIG_DIR, load
for name, overrides in json.loads(sys.argv[1]).items():
    runner.run(load(CONFIG_DIR / f"{name}.toml", overrides=overrides), Path(sys.argv[2]))
"""


def _experiments():
    return [load(CONFIG_DIR / f"{name}.toml", overrides=overrides) for name, overrides in SUBSET.items()]


@pytest.fixture(scope="module")
def here(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("here")
    for experiment in _experiments():
        runner.run(experiment, out)
    return out


def _variants() -> dict[str, dict[str, str]]:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    variants = {
        "no SIMD dispatch": {"NPY_DISABLE_CPU_FEATURES": " ".join(__cpu_dispatch__)},
        "one BLAS thread": {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"},
    }
    if platform.machine() in ("x86_64", "AMD64"):
        variants["OpenBLAS Nehalem kernels"] = {"OPENBLAS_CORETYPE": "Nehalem"}  # SSE only: any x86-64-v2 CPU
        if __cpu_features__.get("AVX2"):
            variants["OpenBLAS Haswell kernels (AMD Zen)"] = {"OPENBLAS_CORETYPE": "Haswell"}
    return variants


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(_variants()))
def test_a_subset_regenerated_on_another_platform_diffs_clean(here, tmp_path, variant):
    env = {**os.environ, **_variants()[variant]}
    subprocess.run([sys.executable, "-c", RUN_SUBSET, json.dumps(SUBSET), str(tmp_path)], cwd=ROOT, env=env, check=True)
    drifts = [d for d in diff_results(here, tmp_path, _experiments()) if not d.loose]
    assert not drifts, "\n".join(map(str, drifts[:20]))
