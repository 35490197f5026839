"""Verdict sentences outside Table 3 follow the data: flip a result table, the sentence changes."""

from pathlib import Path

import pandas as pd

from rigidbench.experiments.kinds.registration import report as registration_report
from rigidbench.experiments.stats import SAME_TO_ROUNDING_DEG

RESULTS = Path(__file__).resolve().parents[1] / "results"


def test_icp_same_pose_sentence_follows_the_spread():
    runs = pd.read_csv(RESULTS / "icp_synthetic.csv")
    study = type("Study", (), {"frontends": []})()
    same = "\n".join(registration_report._registration_findings(runs, study))
    assert "end at the same pose" in same and "within rounding" in same
    moved = runs.copy()
    row = moved.index[(moved.estimator == "dq") & (moved.status == "ok")][0]
    moved.loc[row, "rotation_error_deg"] += 1000 * SAME_TO_ROUNDING_DEG
    apart = "\n".join(registration_report._registration_findings(moved, study))
    assert "end at different poses" in apart and "does not change ICP's result" not in apart
