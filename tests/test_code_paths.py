"""Which code answered: the agreement record that lets a kernel run, the count of problems per path that
provenance keeps, and the warnings `diff` gives when two sets were made by other code (docs/design.md, Secs. 12-13).
"""

import json
import shutil
import warnings

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import agreement, backend
from rigidbench.estimators.errors import KernelNotCheckedWarning
from rigidbench.estimators.geometry import random_rotations
from rigidbench.experiments import config, runner
from rigidbench.experiments.cli import main
from rigidbench.experiments.paths import CONFIG_DIR


def test_the_agreement_record_matches_the_sources():
    # The kernels the tests pass with are the ones recorded: after an edit, `make certify` records them again.
    stale = {method: agreement.changed_sources(method) for method in agreement.METHOD_SOURCES}
    assert not any(stale.values()), f"run `make certify` (the agreement tests, then the record): {stale}"


def _problems(rng, count=()):
    model = rng.uniform(-1, 1, (*count, 12, 3))
    return model, model @ np.swapaxes(random_rotations(rng, count), -1, -2) + 1.0


def test_counting_says_which_path_answered_how_many_problems(rng):
    model, measured = _problems(rng, (6,))
    weights = np.ones((6, 12))
    weights[2, 0] = 1e-100  # beyond the kernel's range of weights (sums.WEIGHT_RANGE): left to the numpy path
    with backend.counting() as counts:
        estimators.get("dq").estimate(model, measured, point_weights=weights)
        estimators.get("dq").estimate(model[0], measured[0])
        with backend.use("numpy"):
            estimators.get("arun-svd").estimate(model, measured)
        estimators.get("scipy-kabsch").estimate(model[0], measured[0])
    assert counts == {"dq": {"compiled": 6, "deferred": 1}, "arun-svd": {"reference": 6}, "scipy-kabsch": {"own": 1}}
    with backend.counting() as outside:
        pass
    assert outside == {}


def test_an_unchecked_kernel_is_not_run_and_says_which_files_changed(rng, monkeypatch):
    monkeypatch.setattr(agreement, "changed_sources", lambda method: ("estimators/dq.py",) if method == "dq" else ())
    monkeypatch.setattr(backend, "_unchecked_warned", set())
    model, measured = _problems(rng)
    with backend.counting() as counts, pytest.warns(KernelNotCheckedWarning, match="estimators/dq.py differs"):
        T = estimators.get("dq").estimate(model, measured)
        estimators.get("horn-quaternion").estimate(model, measured)
    assert counts == {"dq": {"reference": 1}, "horn-quaternion": {"compiled": 1}}
    with backend.use("numpy"):
        assert np.array_equal(T, estimators.get("dq").estimate(model, measured))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per method and process
        estimators.get("dq").estimate(model, measured)


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """A small Table 3 run, published, and a copy of it."""
    folder = tmp_path_factory.mktemp("sets")
    configs = folder / "configs"
    configs.mkdir()
    text = (CONFIG_DIR / "table3.toml").read_text()
    for old, new in (
        ("point_sets = 25", "point_sets = 2"),
        ("noise_draws = 20", "noise_draws = 3"),
        ("sizes = [5, 10, 20, 30]", "sizes = [5]"),
    ):
        assert old in text
        text = text.replace(old, new)
    (configs / "table3.toml").write_text(text)
    experiment = config.load(configs / "table3.toml")
    runner.run(experiment, folder / "a")
    # As if made from a committed tree, whatever the state of the checkout the tests run in.
    _edit_provenance(folder / "a", lambda record: record.update(git_dirty_read=[]))
    shutil.copytree(folder / "a", folder / "b")
    return folder, experiment


def _edit_provenance(folder, change) -> None:
    path = folder / "table3.provenance.json"
    record = json.loads(path.read_text())
    change(record)
    path.write_text(json.dumps(record))


def test_provenance_records_the_paths_and_the_code_of_every_estimator(two_sets):
    folder, experiment = two_sets
    record = json.loads((folder / "a" / "table3.provenance.json").read_text())
    paths = record["code_paths"]
    assert set(paths) == set(experiment.estimators)
    draws = 2 * 3
    seeds = experiment.settings.seed_spread.seeds  # the seed spread's replications are `dq` problems too
    assert paths["dq"] == {"problems": {"compiled": draws * (1 + seeds)}, "code_sha256": agreement.fingerprint("dq")}
    assert paths["open3d-umeyama"]["problems"] == {"own": draws}
    assert isinstance(record["git_dirty_read"], list)


def test_diff_warns_when_the_sets_were_made_by_other_code_or_on_other_paths(two_sets, tmp_path, capsys):
    folder, _ = two_sets
    shutil.copytree(folder / "b", tmp_path / "b")

    def other_code(record):
        record["code_paths"]["dq"] = {"problems": {"reference": 6}, "code_sha256": "0" * 64}

    _edit_provenance(tmp_path / "b", other_code)
    assert main(["diff", str(folder / "a"), str(tmp_path / "b"), "--configs", str(folder / "configs")]) == 0
    said = capsys.readouterr().err
    assert "dq's code differs" in said
    assert "dq ran on the compiled kernel in" in said and "but on the numpy reference path in" in said


def test_diff_strict_refuses_a_set_made_from_uncommitted_changes_to_what_it_read(two_sets, tmp_path, capsys):
    folder, _ = two_sets
    shutil.copytree(folder / "b", tmp_path / "b")
    _edit_provenance(tmp_path / "b", lambda record: record.update(git_dirty_read=["estimators/dq.py"]))
    arguments = ["diff", str(folder / "a"), str(tmp_path / "b"), "--configs", str(folder / "configs")]
    assert main(arguments) == 0
    assert "uncommitted changes to estimators/dq.py" in capsys.readouterr().err
    assert main([*arguments, "--strict"]) == 2
    assert main(["diff", "--strict", str(folder / "a"), str(folder / "b"), "--configs", str(folder / "configs")]) == 0
