"""Result sets are published as one unit: an interrupt leaves the old set or the new one, never a mix or stray files."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rigidbench.experiments import atomic, cellstore, runner
from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.diff import check_provenance

ROOT = Path(__file__).resolve().parents[1]
TINY = {"sizes": [5], "estimators": ["dq", "arun-svd"], "trials": {"point_sets": 2, "noise_draws": 2}}


def _tiny_table3(**overrides):
    return load(CONFIG_DIR / "table3.toml", overrides={**TINY, **overrides})


def _files(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir()) if p.is_file()}


def _assert_whole(folder: Path) -> None:
    """Only the set's files, each matching the hashes its provenance records (beside them, at most the stored
    cells of a run killed before it could remove them: whole cells, which `--resume` reuses)."""
    names = sorted(p.name for p in folder.iterdir() if p.name != cellstore.STORE)
    assert names == [
        "table3.csv",
        "table3.provenance.json",
        "table3_agreement.csv",
        "table3_limits.csv",
        "table3_seeds.csv",
    ], names
    check_provenance(folder, _tiny_table3())


def test_publish_writes_and_replaces_the_whole_set(tmp_path):
    atomic.publish(tmp_path, {"a.csv": "1\n", "b.csv": "2\n"})
    atomic.publish(tmp_path, {"a.csv": "3\n", "b.csv": "4\n"})
    assert _files(tmp_path) == {"a.csv": "3\n", "b.csv": "4\n"}


def test_a_failure_while_staging_keeps_the_old_set(tmp_path, monkeypatch):
    atomic.publish(tmp_path, {"a.csv": "old\n", "b.csv": "old\n"})
    written = []

    def failing(path, text):
        if written:
            raise KeyboardInterrupt  # the second file of the set
        written.append(path)
        Path(path).write_text(text)

    monkeypatch.setattr(atomic, "_fsync_write", failing)
    with pytest.raises(KeyboardInterrupt):
        atomic.publish(tmp_path, {"a.csv": "new\n", "b.csv": "new\n"})
    assert _files(tmp_path) == {"a.csv": "old\n", "b.csv": "old\n"}  # and no staging folder


def test_an_interrupt_while_the_files_move_is_delivered_after_them(tmp_path, monkeypatch):
    atomic.publish(tmp_path, {"a.csv": "old\n", "b.csv": "old\n"})
    replace = os.replace

    def interrupted(source, target):
        replace(source, target)
        if Path(target).parent == tmp_path:  # a file of the set has moved into place
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(atomic.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic.publish(tmp_path, {"a.csv": "new\n", "b.csv": "new\n"})
    assert _files(tmp_path) == {"a.csv": "new\n", "b.csv": "new\n"}


def test_atomic_write_keeps_the_old_file_when_interrupted(tmp_path, monkeypatch):
    path = tmp_path / "table.csv"
    atomic.write_atomically(path, "good\n")

    def interrupted(*_):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        atomic.write_atomically(path, "half")
    assert path.read_text() == "good\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]


# A run in its own process whose file moves are slowed down, announced through a marker file: the test kills it
# while it publishes (fault injection), as SIGTERM from a scheduler or SIGKILL from the OOM killer would.
SLOW_RUN = textwrap.dedent(
    """
    import os, signal, sys, time
    from pathlib import Path
    from rigidbench.experiments import cli, config, runner
    replace = os.replace
    def slow(source, target):
        if Path(target).parent == Path(sys.argv[1]):  # a file of the set moving into place
            Path(sys.argv[2]).touch()
            time.sleep(0.3)
        replace(source, target)
    os.replace = slow
    signal.signal(signal.SIGTERM, cli._terminate)
    overrides = {"sizes": [5], "estimators": ["dq", "arun-svd"], "trials": {"point_sets": 2, "noise_draws": 2}}
    runner.run(config.load(config.CONFIG_DIR / "table3.toml", overrides=overrides), Path(sys.argv[1]))
    """
)


def _killed_while_publishing(out: Path, marker: Path, signal_number: int) -> int:
    process = subprocess.Popen([sys.executable, "-c", SLOW_RUN, str(out), str(marker)], cwd=ROOT)
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert process.poll() is None and time.monotonic() < deadline, "the run ended before it published"
        time.sleep(0.01)
    process.send_signal(signal_number)
    return process.wait(timeout=60)


def test_sigterm_while_publishing_leaves_one_whole_set_and_no_stray_files(tmp_path):
    out = tmp_path / "results"
    runner.run(_tiny_table3(seed=7), out)  # the old set, from another seed
    old = _files(out)
    code = _killed_while_publishing(out, tmp_path / "publishing", signal.SIGTERM)
    assert code == 128 + signal.SIGTERM
    _assert_whole(out)  # SIGTERM waits for the files to move: the new set, complete
    assert _files(out) != old


def test_sigkill_while_publishing_is_detected_and_completed_by_the_next_publish(tmp_path):
    out = tmp_path / "results"
    runner.run(_tiny_table3(seed=7), out)
    code = _killed_while_publishing(out, tmp_path / "publishing", signal.SIGKILL)
    assert code == -signal.SIGKILL
    staging = [p for p in out.iterdir() if p.name.startswith(atomic.STAGING_PREFIX)]
    assert len(staging) == 1 and (staging[0] / atomic.MANIFEST).is_file()
    done = atomic.recover(out)
    assert done and "completed an interrupted publish" in done[0]
    _assert_whole(out)


def test_a_mixed_set_fails_the_provenance_check(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    runner.run(_tiny_table3(), first)
    runner.run(_tiny_table3(seed=7), second)
    (first / "table3.csv").write_bytes((second / "table3.csv").read_bytes())
    with pytest.raises(ValueError, match=r"table3\.csv is not the file its provenance"):
        check_provenance(first, _tiny_table3())


def test_provenance_records_each_files_hash_and_the_lock(tmp_path):
    runner.run(_tiny_table3(), tmp_path)
    record = json.loads((tmp_path / "table3.provenance.json").read_text())
    digest = hashlib.sha256((tmp_path / "table3.csv").read_bytes()).hexdigest()
    assert record["files"]["table3.csv"] == digest
    lock = hashlib.sha256((ROOT / "requirements.lock").read_bytes()).hexdigest()
    assert record["environment"]["lock_sha256"] == lock
    assert record["environment"]["differs_from_lock"] == {}, "the test environment is not the locked one"


def test_out_that_is_a_file_fails_before_any_computation(tmp_path, monkeypatch, capsys):
    def must_not_run(*_):
        raise AssertionError("the experiment ran before --out was checked")

    monkeypatch.setattr(runner, "tables", must_not_run)
    target = tmp_path / "results.csv"
    target.write_text("not a folder")
    assert main(["run", str(CONFIG_DIR / "table3.toml"), "--out", str(target)]) == 2
    assert f"--out {target} is a file, not a folder" in capsys.readouterr().err
    assert main(["run", str(CONFIG_DIR / "table3.toml"), "--out", str(target / "sub")]) == 2
    assert f"lies under {target}, which is a file" in capsys.readouterr().err
