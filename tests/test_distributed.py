"""Cells on Dask and resumable runs: the same result files in-process, on a local cluster and through a scheduler,
after an interrupted run resumed, after a worker died; failures named by their cell (experiments/executors.py,
experiments/cellstore.py)."""

import contextlib
import csv
import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from rigidbench.experiments import config, runner
from rigidbench.experiments.cellstore import STORE, CellStore, code_sha256
from rigidbench.experiments.cli import main, parser
from rigidbench.experiments.config import CONFIG_DIR, Experiment
from rigidbench.experiments.datasets import MissingDataError
from rigidbench.experiments.executors import InProcess, dask_executor
from rigidbench.experiments.kinds import KINDS

BIN = Path(sys.executable).parent
RIGIDBENCH, DASK = BIN / "rigidbench", BIN / "dask"
TIMEOUT = 120.0  # generous: the machine is shared, and a slow poll costs nothing when it succeeds early
TABLE3 = CONFIG_DIR / "table3.toml"
TABLE3_CELLS = 5  # one per size, and the limits of every size together
# icp_synthetic shrunk through the loader (the full config takes ~25 s in-process): every front-end, fewer points,
# and without kiss-icp's own registration, whose answer (kiss-icp 1.3) differs in the last bits from one call to
# the next in one process, so no executor can reproduce it bit for bit (the config's tolerance covers it).
ICP_SMALL = {
    "estimators": ["dq", "arun-svd"],
    "registration": {
        "frontends": ["kdtree", "kdtree+normals", "open3d", "kiss-icp"],
        "synthetic_points": 4000,
    },
}
ICP_CELLS = 8


def _result_set(folder: Path, experiment: Experiment) -> dict[str, Any]:
    """What must agree between two runs: every table byte for byte and its hash in the provenance, except the loose
    timing columns, new on every run by design (docs/design.md, Sec. 12), which are cut out of the comparison."""
    provenance = json.loads((folder / f"{experiment.name}.provenance.json").read_text())
    assert sorted(p.name for p in folder.glob("*.csv")) == sorted(provenance["files"])
    found: dict[str, Any] = {"config_sha256": provenance["config_sha256"]}
    for output in experiment.outputs.values():
        data = (folder / output.file).read_bytes()
        assert hashlib.sha256(data).hexdigest() == provenance["files"][output.file]  # a whole set, not a mix
        loose = {column for column, tolerance in output.tolerance.items() if tolerance.loose}
        if loose:
            rows = list(csv.reader(io.StringIO(data.decode())))
            kept = [i for i, column in enumerate(rows[0]) if column not in loose]
            found[output.file] = [[row[i] for i in kept] for row in rows]
        else:
            found[output.file] = data
            found[f"{output.file} sha256"] = provenance["files"][output.file]
    return found


def _env(scratch: Path) -> dict[str, str]:
    # Dask's scratch space (spilling, locks) goes under the test's folder, not the system's temporary one.
    return {**os.environ, "DASK_TEMPORARY_DIRECTORY": str(scratch)}


def _rigidbench(*args: object, cwd: Path) -> subprocess.CompletedProcess:
    command = [str(RIGIDBENCH), *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, cwd=cwd, env=_env(cwd), timeout=3 * TIMEOUT)


def _counts(stdout: str) -> tuple[int, int]:
    """(computed, resumed) as the command line reports them."""
    found = re.findall(r"^cells: (\d+) computed, (\d+) resumed$", stdout, flags=re.MULTILINE)
    assert len(found) == 1, stdout
    return int(found[0][0]), int(found[0][1])


def _retried_if_the_code_changes(attempt: Callable[[Path], None], folder: Path, tries: int = 3) -> None:
    """`attempt(folder / "attempt-<i>")`, again when the source changed while it ran and it failed.

    Other people edit this working tree meanwhile, and a process that sees other code rightly ignores the cells
    stored by the one before it (experiments/cellstore.py), which would fail a resume for no fault of the code.
    """
    for i in range(tries):
        before = code_sha256.__wrapped__()  # not cached: the source as it is now
        try:
            attempt(folder / f"attempt-{i}")
            return
        except AssertionError:
            if code_sha256.__wrapped__() == before or i == tries - 1:
                raise


def _stored(out: Path) -> list[Path]:
    return sorted((out / STORE).glob("*/*/*.json"))


def _wait_for(condition: Callable[[], Any], what: str, process: subprocess.Popen | None = None) -> Any:
    deadline = time.monotonic() + TIMEOUT
    while not (found := condition()):
        if process is not None and process.poll() is not None:
            pytest.fail(f"the process ended (exit {process.returncode}) before {what}")
        if time.monotonic() > deadline:
            pytest.fail(f"no {what} within {TIMEOUT:.0f} s")
        time.sleep(0.02)
    return found


def _start(*args: object, cwd: Path) -> subprocess.Popen:
    """`rigidbench ARGS` in the background, its output in files (a pipe nobody reads could block it)."""
    with open(cwd / "stdout.txt", "w") as stdout, open(cwd / "stderr.txt", "w") as stderr:
        return subprocess.Popen(
            [str(RIGIDBENCH), *map(str, args)], stdout=stdout, stderr=stderr, cwd=cwd, env=_env(cwd)
        )


def _finish(process: subprocess.Popen, cwd: Path) -> tuple[int, str, str]:
    try:
        code = process.wait(timeout=3 * TIMEOUT)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        raise
    return code, (cwd / "stdout.txt").read_text(), (cwd / "stderr.txt").read_text()


@dataclass
class Cluster:
    address: str
    client: Any  # a distributed.Client, for the test's own look at the workers


def _address(scheduler_file: Path) -> str | None:
    try:
        return json.loads(scheduler_file.read_text())["address"]
    except (OSError, ValueError, KeyError):  # not written yet, or half written
        return None


@pytest.fixture(scope="module")
def cluster(tmp_path_factory) -> Iterator[Cluster]:
    """A `dask scheduler` and two single-threaded `dask worker` processes on 127.0.0.1, as a user starts them."""
    if not DASK.is_file():
        pytest.skip("the dask command line is not installed (the distributed extra)")
    distributed = pytest.importorskip("distributed")
    folder = tmp_path_factory.mktemp("cluster")
    scheduler_file = folder / "scheduler.json"
    processes: list[subprocess.Popen] = []

    def spawn(name: str, *args: object) -> None:
        with open(folder / f"{name}.log", "w") as log:
            processes.append(
                subprocess.Popen(
                    [str(DASK), *map(str, args)], stdout=log, stderr=subprocess.STDOUT, cwd=folder, env=_env(folder)
                )
            )

    try:
        # Without a dashboard the scheduler still serves HTTP routes, on 8787 unless told: any free port instead.
        spawn(
            "scheduler",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--scheduler-file",
            scheduler_file,
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",
        )
        _wait_for(lambda: _address(scheduler_file), "scheduler file", processes[0])
        for i in range(2):
            spawn(
                f"worker{i}",
                "worker",
                "--scheduler-file",
                scheduler_file,
                "--nthreads",
                "1",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--local-directory",
                folder / f"worker{i}",
            )
        with distributed.Client(scheduler_file=str(scheduler_file), timeout="30s") as client:
            client.wait_for_workers(2, timeout=TIMEOUT)
            yield Cluster(_address(scheduler_file), client)
    finally:
        # One at a time, workers first (a nanny stops its worker on SIGTERM): a worker whose scheduler goes away
        # while it closes hangs until its nanny kills it 8 s later.
        for process in reversed(processes):
            process.terminate()
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


@pytest.fixture(scope="module")
def table3(tmp_path_factory) -> dict[str, Any]:
    """table3 run in-process through the command line: what every other way of running it must reproduce."""
    out = tmp_path_factory.mktemp("table3-in-process")
    result = _rigidbench("run", TABLE3, "--out", out / "out", cwd=out)
    assert result.returncode == 0, result.stderr
    assert _counts(result.stdout) == (TABLE3_CELLS, 0)
    return _result_set(out / "out", config.load(TABLE3))


@pytest.fixture(scope="module")
def icp_small() -> Experiment:
    return config.load(CONFIG_DIR / "icp_synthetic.toml", overrides=ICP_SMALL)


@pytest.fixture(scope="module")
def icp_reference(icp_small, tmp_path_factory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("icp-in-process")
    counts = runner.CellCounts()
    runner.run(icp_small, out, executor=InProcess(), counts=counts)
    assert counts == runner.CellCounts(computed=ICP_CELLS, resumed=0)
    return _result_set(out, icp_small)


@pytest.mark.slow
def test_table3_is_identical_on_a_local_cluster(table3, tmp_path):
    result = _rigidbench("run", TABLE3, "--out", tmp_path / "out", "--workers", 2, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert _counts(result.stdout) == (TABLE3_CELLS, 0)
    assert _result_set(tmp_path / "out", config.load(TABLE3)) == table3
    assert not (tmp_path / "out" / STORE).exists()  # published: the stored cells are gone


@pytest.mark.slow
def test_table3_is_identical_through_a_scheduler(table3, cluster, tmp_path):
    result = _rigidbench("run", TABLE3, "--out", tmp_path / "out", "--scheduler", cluster.address, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert _counts(result.stdout) == (TABLE3_CELLS, 0)
    assert _result_set(tmp_path / "out", config.load(TABLE3)) == table3


@pytest.mark.slow
@pytest.mark.parametrize("where", ["workers", "scheduler"])
def test_icp_synthetic_is_identical_on_dask(icp_small, icp_reference, where, request, tmp_path):
    import dask

    options = {"workers": 2} if where == "workers" else {"scheduler": request.getfixturevalue("cluster").address}
    counts = runner.CellCounts()
    with dask.config.set({"temporary-directory": str(tmp_path)}), dask_executor(**options) as executor:
        runner.run(icp_small, tmp_path / "out", executor=executor, counts=counts)
    assert counts == runner.CellCounts(computed=ICP_CELLS, resumed=0)
    assert _result_set(tmp_path / "out", icp_small) == icp_reference


@pytest.mark.slow
@pytest.mark.parametrize("number", [signal.SIGKILL, signal.SIGTERM], ids=lambda n: n.name)
def test_an_interrupted_run_resumes_to_the_same_files(table3, number, tmp_path):
    def attempt(folder: Path) -> None:
        folder.mkdir()
        out = folder / "out"
        process = _start("run", TABLE3, "--out", out, cwd=folder)
        _wait_for(lambda: _stored(out), "stored cell", process)
        process.send_signal(number)
        code, _, stderr = _finish(process, folder)
        assert code == {signal.SIGKILL: -signal.SIGKILL, signal.SIGTERM: 128 + signal.SIGTERM}[number], stderr
        stored = len(_stored(out))
        assert 1 <= stored < TABLE3_CELLS, "the run finished before it was interrupted"
        assert not list(out.glob("*.csv")) and not list(out.glob("*.json"))  # nothing published
        if number != signal.SIGKILL:  # an interrupted save removes its temporary file
            assert not list((out / STORE).rglob("*.tmp"))

        result = _rigidbench("run", TABLE3, "--out", out, "--resume", cwd=folder)
        assert result.returncode == 0, result.stderr
        assert _counts(result.stdout) == (TABLE3_CELLS - stored, stored)
        assert _result_set(out, config.load(TABLE3)) == table3
        assert not (out / STORE).exists()

    _retried_if_the_code_changes(attempt, tmp_path)


@pytest.mark.slow
def test_a_changed_config_does_not_reuse_stored_cells(capsys, tmp_path):
    estimators = ["dq"]
    original = config.load(TABLE3, overrides={"estimators": estimators})
    runner.tables(original, estimators, store=CellStore(tmp_path / "out", original, estimators))  # stored, unpublished
    assert len(_stored(tmp_path / "out")) == TABLE3_CELLS
    shutil.copytree(tmp_path / "out", tmp_path / "changed-out")
    changed = tmp_path / "changed" / "table3.toml"  # the same experiment name, another seed
    changed.parent.mkdir()
    changed.write_text(TABLE3.read_text().replace("seed = 1991\n", "seed = 1992\n", 1))
    assert config.load(changed).seed == 1992

    assert main(["run", str(changed), "--out", str(tmp_path / "changed-out"), "--estimators", "dq", "--resume"]) == 0
    assert _counts(capsys.readouterr().out) == (TABLE3_CELLS, 0)
    assert main(["run", str(TABLE3), "--out", str(tmp_path / "out"), "--estimators", "dq", "--resume"]) == 0
    assert _counts(capsys.readouterr().out) == (0, TABLE3_CELLS)  # the control: the original's cells are reused
    assert (tmp_path / "out" / "table3.csv").read_bytes() != (tmp_path / "changed-out" / "table3.csv").read_bytes()


@pytest.mark.slow
def test_a_killed_worker_still_gives_the_same_files(table3, cluster, tmp_path):
    out = tmp_path / "out"
    process = _start("run", TABLE3, "--out", out, "--scheduler", cluster.address, cwd=tmp_path)
    try:
        _wait_for(lambda: _stored(out), "stored cell", process)
        running = cluster.client.processing
        busy = _wait_for(lambda: sorted(w for w, keys in running().items() if keys), "busy worker", process)
        # The worker process itself, where the cell runs (its nanny, which the fixture started, restarts it).
        pid = cluster.client.run(os.getpid, workers=busy[:1])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        code, stdout, stderr = _finish(process, tmp_path)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        cluster.client.wait_for_workers(2, timeout=TIMEOUT)  # for the tests after this one
    assert code == 0, stderr
    assert _counts(stdout) == (TABLE3_CELLS, 0)
    assert _result_set(out, config.load(TABLE3)) == table3


def test_workers_without_the_distributed_extra_say_what_to_install(tmp_path):
    # None in sys.modules makes `import dask` fail as it does where the extra is not installed.
    code = (
        "import sys; sys.modules['dask'] = sys.modules['distributed'] = None; "
        "from rigidbench.experiments.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    command = [sys.executable, "-c", code, "run", str(TABLE3), "--out", str(tmp_path / "out"), "--workers", "2"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=TIMEOUT)
    assert result.returncode != 0
    assert "'distributed' extra" in result.stderr and "pip install 'rigidbench[distributed]'" in result.stderr
    assert not (tmp_path / "out").exists()  # refused before any cell ran


@pytest.mark.slow
def test_an_in_process_run_does_not_import_dask(tmp_path):
    code = """if True:
        import json, sys
        from pathlib import Path

        def dask_modules():
            return sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed"))

        from rigidbench.experiments import cli
        seen = {"import rigidbench.experiments.cli": dask_modules()}
        from rigidbench.experiments import config, runner
        experiment = config.load(sys.argv[1], overrides={"estimators": ["dq"]})
        runner.run(experiment, Path(sys.argv[2]) / "library")
        seen["runner.run"] = dask_modules()
        cli.main(["run", sys.argv[1], "--out", str(Path(sys.argv[2]) / "cli"), "--estimators", "dq"])
        seen["rigidbench run"] = dask_modules()
        print(json.dumps(seen))
    """
    command = [sys.executable, "-c", code, str(TABLE3), str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=TIMEOUT)
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.splitlines()[-1])
    assert seen == {"import rigidbench.experiments.cli": [], "runner.run": [], "rigidbench run": []}
    assert (tmp_path / "library" / "table3.csv").read_bytes() == (tmp_path / "cli" / "table3.csv").read_bytes()


def test_a_failing_cell_is_named_and_the_others_are_kept(monkeypatch, capsys, tmp_path):
    estimators, failing = ["dq", "arun-svd"], (10,)
    experiment = config.load(TABLE3, overrides={"estimators": estimators})
    module = KINDS[experiment.kind].run_module()
    run_cell = module.run_cell

    def fails_at_size_10(experiment, names, key, data_dir=None):
        if key == failing:
            raise RuntimeError("injected failure")
        return run_cell(experiment, names, key, data_dir)

    monkeypatch.setattr(module, "run_cell", fails_at_size_10)
    out = tmp_path / "out"
    with pytest.raises(runner.CellsFailedError) as raised:
        runner.run(experiment, out)
    assert list(raised.value.failures) == [failing]
    assert isinstance(raised.value.failures[failing], RuntimeError)
    assert "cell (10,): RuntimeError: injected failure" in str(raised.value)
    assert "table3: cell (10,) failed: RuntimeError: injected failure" in capsys.readouterr().err
    store = CellStore(out, experiment, estimators)
    keys = module.cells(experiment, estimators)
    assert [key for key in keys if store.load(key) is None] == [failing]
    assert not list(out.glob("*.csv"))

    args = ["run", str(TABLE3), "--out", str(out), "--estimators", ",".join(estimators), "--resume"]
    assert main(args) == 1  # still failing: reported by the command line, the others resumed
    assert "cell (10,) failed: RuntimeError: injected failure" in capsys.readouterr().err
    monkeypatch.setattr(module, "run_cell", run_cell)  # the fix
    assert main(args) == 0
    assert _counts(capsys.readouterr().out) == (1, len(keys) - 1)
    runner.run(experiment, tmp_path / "uninterrupted")
    assert _result_set(out, experiment) == _result_set(tmp_path / "uninterrupted", experiment)


@pytest.mark.parametrize("where", ["in-process", "scheduler"])
def test_missing_data_skips_the_experiment_rather_than_failing_its_cells(where, request, tmp_path):
    # MissingDataError, not a CellsFailedError listing every cell: the command line says "skipped", `reproduce` goes on.
    one_cell = {
        "estimators": ["dq"],
        "registration": {"pairs": ["bun000<-bun045"], "frontends": ["kdtree"]},
    }
    experiment = config.load(CONFIG_DIR / "icp_bunny.toml", overrides=one_cell)
    if where == "scheduler":
        executor = dask_executor(scheduler=request.getfixturevalue("cluster").address)
    else:
        executor = contextlib.nullcontext(InProcess())
    with executor as cells, pytest.raises(MissingDataError, match="stanford-bunny"):
        runner.run(experiment, tmp_path / "out", data_dir=tmp_path / "no-data", executor=cells)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_run_and_reproduce_take_the_cell_options(command):
    given = [command, *(["table3.toml"] if command == "run" else [])]
    args = parser().parse_args([*given, "--scheduler", "tcp://127.0.0.1:8786", "--resume"])
    assert (args.workers, args.scheduler, args.resume) == (None, "tcp://127.0.0.1:8786", True)
    assert parser().parse_args([*given, "--workers", "2"]).workers == 2
    with pytest.raises(SystemExit):  # one place to run the cells, not two
        parser().parse_args([*given, "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"])
