"""The scale benchmark's section of results/benchmarks.md and its line in the report, from JSON written here."""

import json

from rigidbench.experiments import benchmarks, report
from rigidbench.experiments.benchmarks import Subject
from rigidbench.experiments.cli import main
from rigidbench.experiments.report_context import ReportContext


def _bench(scenario, n, subject, median, problems=1, **info):
    return {
        "fullname": f"tests/benchmarks/test_x.py::{scenario}[{subject}-{n}]",
        "extra_info": {"scenario": scenario, "n": n, "subject": subject, "problems": problems, **info},
        "stats": {"median": median},
    }


COMMON = {
    "config": "table3_large",
    "point_sets": 250,
    "noise_draws": 20,
    "sizes": [5, 10, 20, 30],
    "estimators": 5,
    "cells": 4,
    "estimates": 100_000,
    "cpu_count": 2,
}


def _scale(subject, wall, workers, peaks, **more):
    rates = {"cells_per_s": 4 / wall, "estimates_per_s": 100_000 / wall}
    return _bench(
        "scale",
        0,
        subject,
        wall,
        100_000,
        **COMMON,
        **rates,
        wall_s=wall,
        workers=workers,
        peak_mib_per_worker=peaks,
        **more,
    )


UNSET = {"OMP_NUM_THREADS": None, "OPENBLAS_NUM_THREADS": None}
ONE = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
IN_PROCESS = _scale(
    Subject.SCALE_IN_PROCESS,
    16.0,
    1,
    [900.0],
    peak_before_mib=850.0,
    thread_environment=[UNSET],
    cell_seconds=[[5, 7.0], [10, 3.0], [20, 3.0], [30, 3.0]],
)
ON_DASK = _scale(
    Subject.SCALE_ON_DASK,
    10.0,
    2,
    [410.0, 420.0],
    startup_s=4.5,
    thread_environment=[ONE, ONE],
    worker_cell_seconds=[[7.5, 1.0], [3.2, 3.1, 2.0]],
    differing_columns=[],
)


def _document(*scale):
    rows = [_bench("single", 30, "A.T @ B", 1e-6), _bench("single", 30, "dq", 3e-6)]
    return {"benchmarks": [*rows, *scale], "machine_info": {"cpu": {"brand_raw": "Test CPU", "count": 2}}}


def _rendered(tmp_path, document) -> str:
    path = tmp_path / "bench.json"
    path.write_text(json.dumps(document))
    out = tmp_path / "benchmarks.md"
    assert main(["bench-report", str(path), "--out", str(out), "--summary", str(tmp_path / "benchmarks.json")]) == 0
    return out.read_text()


def test_scale_section_shows_the_speed_up_and_the_core_count(tmp_path):
    text = _rendered(tmp_path, _document(IN_PROCESS, ON_DASK))
    assert "## Scale: cells on Dask" in text
    assert "Speed-up on 2 local workers against in-process: 1.60x**, on 2 logical cores" in text
    assert "| in-process | 1 | 16.0 | 0.25 | 6,250 | 900 |" in text
    assert "| local Dask workers | 2 | 10.0 | 0.4 | 10,000 | 410, 420 |" in text
    assert "7.0 s (N = 5), 3.0 s (N = 10)" in text and "give 1.78x" in text  # {7} and {3, 3, 3}: 9 s of 16
    assert "(4.0 s) and paid by every worker, the best split gives 1.60x" in text  # 4 + {3, 3}: 10 s of 16
    assert "took 4.5 s, not counted" in text and "850 MiB before this run" in text
    assert "the in-process ones, value for value" in text and "worker 1 8.5 s (2 cells), worker 2 8.3 s (3" in text
    assert "OMP_NUM_THREADS=1, OPENBLAS_NUM_THREADS=1 (Dask's default), in-process with none set" in text


def test_tables_that_differ_are_named(tmp_path):
    differing = ON_DASK | {"extra_info": ON_DASK["extra_info"] | {"differing_columns": ["limits.probability_at_most"]}}
    text = _rendered(tmp_path, _document(IN_PROCESS, differing))
    assert "differ from the in-process ones in `limits.probability_at_most`" in text


def test_the_report_gets_one_line_from_the_slim_json(tmp_path):
    _rendered(tmp_path, _document(IN_PROCESS, ON_DASK))
    section = report.benchmarks_section(ReportContext(tmp_path, tmp_path / "paper"))
    assert "2 local Dask workers ran it in 10.0 s against 16.0 s in-process, a 1.60x speed-up on 2 logical" in section
    assert "gives 1.60x with the one-time work repeated on every worker" in section


def test_no_scale_runs_no_section(tmp_path):
    text = _rendered(tmp_path, _document())
    assert "Scale" not in text
    assert benchmarks.scale_summary(tmp_path / "benchmarks.json") == ""
    assert "Scale" not in report.benchmarks_section(ReportContext(tmp_path, tmp_path / "paper"))


def test_in_process_alone_has_no_speed_up(tmp_path):
    text = _rendered(tmp_path, _document(IN_PROCESS))
    assert "## Scale: cells on Dask" in text and "no speed-up" in text and "Speed-up on" not in text
    assert benchmarks.scale_summary(tmp_path / "benchmarks.json") == ""


def test_best_split_tries_every_assignment():
    assert benchmarks.best_split([7.0, 3.0, 3.0, 3.0], 2) == 9.0
    assert benchmarks.best_split([3.0, 3.0, 2.0, 2.0, 2.0], 2) == 6.0  # greedy by size would give 7
    assert benchmarks.best_split([3.0, 3.0, 3.0, 3.0], 2, once=4.0) == 10.0
    assert benchmarks.best_split([5.0], 2, once=1.0) == 6.0  # a worker without cells pays nothing
