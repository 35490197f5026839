"""The lists of packages come from the distribution's own metadata: one source for provenance and the CLI."""

import pytest

from rigidbench.experiments import distribution


@pytest.mark.parametrize(
    ("module", "extra"),
    [
        ("pandas", "experiments"),
        ("matplotlib", "experiments"),
        ("tqdm", "experiments"),
        ("open3d", "open3d"),
        ("kiss_icp", "kiss-icp"),
        ("evo", "peers"),
        ("dask", "distributed"),
        ("distributed", "distributed"),
        ("numpy", None),
        ("not_a_dependency", None),
    ],
)
def test_a_missing_import_names_the_extra_that_provides_it(module, extra):
    assert distribution.extra_providing(module) == extra


def test_provenance_records_every_package_a_run_can_use_and_no_development_tool():
    recorded = distribution.recorded_packages()
    assert recorded[0] == "rigidbench" and len(set(recorded)) == len(recorded)
    # evo runs in the committed configs (the evo-umeyama peer): it was missing from the hand-kept list.
    assert {"numpy", "scipy", "numba", "pandas", "matplotlib", "open3d-cpu", "kiss-icp", "evo"} <= set(recorded)
    assert not {"pytest", "ruff", "hypothesis"} & set(recorded)


def test_the_bundled_peers_are_the_distributions_own_entry_points():
    names = distribution.bundled_estimators()
    assert names[-3:] == ["evo-umeyama", "open3d-umeyama", "scipy-kabsch"] and "dq" in names
    assert not any(name.startswith("historical-") for name in names)
