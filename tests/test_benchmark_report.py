"""The benchmark report and baseline comparison, on pytest-benchmark JSON written here."""

import json

import pytest

from rigidbench.experiments import benchmarks
from rigidbench.experiments.cli import main


def _bench(scenario, n, subject, median, problems=1):
    return {
        "fullname": f"tests/benchmarks/test_speed.py::{scenario}[{subject}-{n}]",
        "extra_info": {"scenario": scenario, "n": n, "subject": subject, "problems": problems},
        "stats": {"median": median},
    }


def _document(scale=1.0, dq_batch=0.9e-2):
    rows = [
        _bench("batch", 30, "batched A.T @ B", 0.13e-2 * scale, 10_000),
        _bench("batch", 30, "open3d, one call per problem", 2.3e-3 * scale, 1_000),
        _bench("single", 30, "open3d", 2.5e-6 * scale),
        _bench("single", 30, "open3d + conversion", 9e-6 * scale),
        _bench("single", 30, "A.T @ B", 1e-6 * scale),
        _bench("single", 30, "dq", 3e-6 * scale),
        _bench("batch", 30, "dq", dq_batch * scale, 10_000),
    ]
    cold = _bench("cold", 0, "compiling the kernels, then a first call", 48.0)
    cold["extra_info"].update(import_s=0.3, first_call_s=0.4)
    return {
        "benchmarks": [*rows, cold],
        "machine_info": {"cpu": {"brand_raw": "Test CPU", "count": 2}, "python_version": "3.11"},
    }


def _write(tmp_path, name, document):
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


def test_targets_are_ratios_within_one_run(tmp_path):
    frame, _ = benchmarks.load(_write(tmp_path, "a.json", _document()))
    against_conversion, against_fit, _, batch, _ = benchmarks.TARGETS
    assert against_conversion.value(frame, "dq") == pytest.approx(3 / 9)
    assert against_fit.value(frame, "dq") == pytest.approx(3 / 2.5)
    assert batch.value(frame, "dq") == pytest.approx(0.9e-6 / 2.3e-6)


def test_report_says_met_and_missed(tmp_path):
    path = _write(tmp_path, "a.json", _document())
    out = tmp_path / "benchmarks.md"
    assert main(["bench-report", str(path), "--out", str(out)]) == 0
    text = out.read_text()
    assert "0.33x met" in text  # single N = 30 against open3d with the conversion, at most 0.5x
    assert "0.39x missed (1.57x over)" in text  # batch per problem against open3d per call, at most 0.25x
    assert "Test CPU" in text and "not measured" in text
    assert "into an empty cache" in text and "48 s" in text and "first estimate 0.40 s" in text


def test_compare_normalises_by_the_runs_own_reference(tmp_path, capsys):
    baseline = _write(tmp_path, "base.json", _document())
    slower_machine = _write(tmp_path, "slow.json", _document(scale=3.0))
    assert main(["bench-compare", str(baseline), str(slower_machine)]) == 0  # everything 3x: no regression
    regressed = _write(tmp_path, "regressed.json", _document(dq_batch=1.5e-2))
    assert main(["bench-compare", str(baseline), str(regressed)]) == 1
    out = capsys.readouterr()
    assert "REGRESSION" in out.out and "batch[dq-30]" in out.out and "30%" in out.err


def test_summary_json_drops_the_raw_rounds(tmp_path):
    document = _document()
    for bench in document["benchmarks"]:
        bench["stats"]["data"] = [0.1] * 1000
    path = _write(tmp_path, "raw.json", document)
    assert (
        main(["bench-report", str(path), "--out", str(tmp_path / "b.md"), "--summary", str(tmp_path / "s.json")]) == 0
    )
    summary = json.loads((tmp_path / "s.json").read_text())
    assert all("data" not in b["stats"] and "median" in b["stats"] for b in summary["benchmarks"])
    assert benchmarks.load(tmp_path / "s.json")[0].equals(benchmarks.load(path)[0])
