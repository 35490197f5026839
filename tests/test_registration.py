"""The registration kind runs the front-ends its config lists and no others, records only the sections it reads, and
a report of a folder holding just that result set has just its section."""

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR, build_experiment, load
from rigidbench.experiments.kinds.registration import OWN_KISS_ICP, OWN_KISS_ICP_VARIANT

SYNTHETIC = (CONFIG_DIR / "icp_synthetic.toml").read_text()
ESTIMATORS = ["dq", "arun-svd"]


def _one_pair(frontends: list[str]) -> str:
    """icp_synthetic with two estimators, the listed front-ends and few points (its one pair)."""
    text = re.sub(r"(?m)^name = .*\n", "", SYNTHETIC)  # the name defaults to the file's own
    text = re.sub(r"(?m)^estimators = .*$", f"estimators = {json.dumps(ESTIMATORS)}", text)
    text = re.sub(r"(?m)^frontends = .*$", f"frontends = {json.dumps(frontends)}", text)
    return text.replace("synthetic_points = 20000", "synthetic_points = 3000")


@pytest.fixture(scope="module")
def kdtree_only(tmp_path_factory) -> Path:
    """The results folder of a `rigidbench run` of a one-pair, kdtree-only registration config."""
    folder = tmp_path_factory.mktemp("kdtree-only")
    config = folder / "icp_synthetic.toml"  # the name defaults to the stem: the committed one's, which it shrinks
    config.write_text(_one_pair(["kdtree"]))
    assert main(["run", str(config), "--out", str(folder / "results")]) == 0
    return folder / "results"


def test_a_kdtree_only_config_yields_exactly_the_kdtree_rows(kdtree_only):
    runs = pd.read_csv(kdtree_only / "icp_synthetic.csv")
    assert list(runs.frontend) == ["kdtree"] * len(ESTIMATORS)
    assert sorted(runs.estimator) == sorted(ESTIMATORS)  # no kiss-icp (own registration) row
    history = pd.read_csv(kdtree_only / "icp_synthetic_history.csv")
    assert set(history.frontend) == {"kdtree"}


def test_the_provenance_holds_only_the_sections_the_experiment_reads(kdtree_only):
    config = json.loads((kdtree_only / "icp_synthetic.provenance.json").read_text())["config"]
    assert config["name"] == "icp_synthetic" and config["registration"]["frontends"] == ["kdtree"]
    assert {"motion", "noise", "registration"} <= set(config)  # the synthetic pair reads its motion and noise
    assert "kiss_icp_own" not in config["registration"]
    bunny = load(CONFIG_DIR / "icp_bunny.toml").as_dict()
    assert "motion" not in bunny and "noise" not in bunny and "registration" in bunny


def test_a_report_of_one_result_set_has_its_section_and_one_left_out_line(kdtree_only, tmp_path):
    assert main(["report", "--results", str(kdtree_only), "--out", str(tmp_path / "report.md")]) == 0
    report = (tmp_path / "report.md").read_text()
    assert len(re.findall(r"(?m)^## ICP", report)) == 1 and "(`icp_synthetic`)" in report
    assert "No results" not in report and "## Speed against peers" not in report
    (line,) = [line for line in report.splitlines() if "Left out" in line]
    assert "`icp_bunny`" in line and "`table3`" in line and "`icp_synthetic`" not in line


def test_kiss_icp_own_registration_is_a_front_end_of_its_own(tmp_path):
    from rigidbench.experiments.kinds.registration import run

    path = tmp_path / "icp_synthetic.toml"
    path.write_text(_one_pair(["kdtree", OWN_KISS_ICP_VARIANT]))
    cells = run.cells(load(path), ESTIMATORS)
    assert cells == [(0, "kdtree", "dq"), (0, "kdtree", "arun-svd"), (0, OWN_KISS_ICP_VARIANT, OWN_KISS_ICP)]
    path.write_text(_one_pair([OWN_KISS_ICP_VARIANT]))
    assert run.cells(load(path), ESTIMATORS) == [(0, OWN_KISS_ICP_VARIANT, OWN_KISS_ICP)]


@pytest.mark.parametrize("name", ["icp_bunny", "icp_synthetic", "icp_lidar", "icp_3dmatch"])
def test_a_record_made_with_kiss_icp_own_reads_as_todays_config(name):
    # Result sets made before the front-end name recorded `kiss_icp_own = true` beside every dataset's motion and
    # noise: the report and diff read them as the committed config says today.
    today = load(CONFIG_DIR / f"{name}.toml")
    old = json.loads(json.dumps(today.as_dict()))  # as the provenance JSON stores it
    frontends = old["registration"]["frontends"]
    assert frontends[-1] == OWN_KISS_ICP_VARIANT
    old["registration"] = old["registration"] | {"frontends": frontends[:-1], "kiss_icp_own": True}
    old = {"motion": {"axis": [3.0, 4.0, 6.0], "angle_deg": 36.0, "translation": [7.0, 8.0, 13.0]}} | old
    old = {"noise": {"kind": "gaussian", "sigma": 0.5}} | old
    assert build_experiment(old, "old.provenance.json") == today
