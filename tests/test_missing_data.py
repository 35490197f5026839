"""Absent data is a lab's everyday situation: `rigidbench run` of an experiment whose scans are missing skips it with
one warning on stderr and exits 0, so that CI without the data still passes on everything else."""

import pytest

from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR

NEEDS_DATA = ["icp_bunny", "icp_lidar", "icp_3dmatch", "trajectories"]


@pytest.mark.parametrize("name", NEEDS_DATA)
def test_run_without_its_data_warns_once_and_exits_0(name, tmp_path, capsys):
    empty = tmp_path / "data"
    empty.mkdir()
    out = tmp_path / "out"
    code = main(
        ["run", str(CONFIG_DIR / f"{name}.toml"), "--estimators", "dq", "--data-dir", str(empty), "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("rigidbench: warning: skipped")]
    assert len(warnings) == 1, err
    assert name in warnings[0] and str(empty) in warnings[0]  # which experiment, and where the data was looked for
    assert not out.exists()  # nothing is written for it
