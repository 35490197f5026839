"""Provenance that can be checked: the commit and the changes since it, the CPU and the BLAS, and a report that says
where result sets were made on different commits or machines."""

import json
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest

from rigidbench.experiments import provenance, runner
from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.report import environment_section
from rigidbench.experiments.report_context import ReportContext

ROOT = Path(__file__).resolve().parents[1]
TINY = {"sizes": [5], "estimators": ["dq", "arun-svd"], "trials": {"point_sets": 2, "noise_draws": 2}}
needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(repo: Path, *args: str) -> str:
    command = ["git", "-c", "user.name=test", "-c", "user.email=test@example.invalid", *args]
    return subprocess.run(command, cwd=repo, capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path, monkeypatch) -> Path:
    """A git repository standing in for the code's checkout: a package, committed results and an output folder."""
    repo = tmp_path / "repo"
    for name in ("pkg/provenance.py", "pkg/module.py", "results/table.csv", "paper/report.md", "out/table.csv"):
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        (repo / name).write_text("committed\n")
    _git(repo, "init", "--quiet")
    _git(repo, "add", ".")
    _git(repo, "commit", "--quiet", "-m", "initial")
    monkeypatch.setattr(provenance, "CODE_FILE", repo / "pkg" / "provenance.py")
    monkeypatch.setattr(provenance, "COMMITTED_OUTPUTS", (repo / "results", repo / "paper"))
    return repo


@needs_git
def test_the_recorded_commit_is_head_and_exists():
    state = provenance.git_state()
    head = _git(ROOT, "rev-parse", "HEAD")
    assert state["git_commit"] == head and state["git_unavailable"] is None
    assert subprocess.run(["git", "cat-file", "-e", f"{head}^{{commit}}"], cwd=ROOT).returncode == 0


@needs_git
def test_a_clean_checkout_is_not_dirty(checkout):
    state = provenance.git_state()
    assert state["git_commit"] == _git(checkout, "rev-parse", "HEAD")
    assert (state["git_dirty"], state["git_dirty_files"], state["git_dirty_paths"]) == (False, 0, [])


@needs_git
def test_a_modified_tracked_file_makes_it_dirty_and_is_named(checkout):
    (checkout / "pkg" / "module.py").write_text("changed\n")
    state = provenance.git_state()
    assert (state["git_dirty"], state["git_dirty_files"], state["git_dirty_paths"]) == (True, 1, ["pkg/module.py"])


@needs_git
def test_outputs_and_untracked_files_do_not_make_it_dirty(checkout):
    for name in ("results/table.csv", "paper/report.md", "out/table.csv"):
        (checkout / name).write_text("regenerated\n")
    (checkout / "pkg" / "scratch.py").write_text("untracked\n")
    assert provenance.git_state(out_dir=checkout / "out")["git_dirty"] is False
    assert provenance.git_state()["git_dirty_paths"] == ["out/table.csv"]  # another output folder's file is code


@needs_git
def test_staged_renames_and_many_changes_are_counted_with_the_paths_capped(checkout):
    _git(checkout, "mv", "pkg/module.py", "pkg/renamed module.py")
    for i in range(provenance.DIRTY_PATHS_KEPT + 5):
        (checkout / "pkg" / f"extra{i:02d}.py").write_text("new\n")
    _git(checkout, "add", "pkg")
    state = provenance.git_state()
    assert state["git_dirty_files"] == provenance.DIRTY_PATHS_KEPT + 6
    kept = provenance.DIRTY_PATHS_KEPT
    assert len(state["git_dirty_paths"]) == kept and "pkg/module.py" not in state["git_dirty_paths"]


def test_without_git_the_commit_is_null_with_the_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no git executable on it
    state = provenance.git_state()
    assert state["git_commit"] is None and state["git_dirty"] is None
    assert state["git_unavailable"] == "git is not installed"


@needs_git
def test_outside_a_checkout_the_commit_is_null_with_the_reason(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    monkeypatch.setattr(provenance, "CODE_FILE", tmp_path / "pkg" / "provenance.py")
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))  # never the checkout of a folder above
    state = provenance.git_state()
    assert state["git_commit"] is None and "rev-parse" in state["git_unavailable"]


@needs_git
def test_a_copy_of_the_code_inside_another_checkout_records_no_commit(checkout, monkeypatch):
    (checkout / "site-packages").mkdir()
    monkeypatch.setattr(provenance, "CODE_FILE", checkout / "site-packages" / "provenance.py")
    state = provenance.git_state()
    assert state["git_commit"] is None and "not tracked" in state["git_unavailable"]


def test_a_whole_record_is_written_without_git(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    experiment = load(CONFIG_DIR / "table3.toml", overrides=TINY)
    record = json.loads(provenance.result_set(experiment, {})[provenance.provenance_name(experiment)])
    assert record["git_commit"] is None and record["git_unavailable"] == "git is not installed"


def test_the_cpu_model_and_blas_are_named_on_this_machine():
    assert isinstance(provenance.cpu_model(), str) and provenance.cpu_model().strip()
    found = provenance.linear_algebra()
    for api in ("blas", "lapack"):
        assert all(isinstance(found[api][k], str) and found[api][k] not in ("", "unknown") for k in ("name", "version"))
    assert found["runtime"] or found["runtime_unavailable"]
    for library in found["runtime"]:
        assert library["architecture"] and library["num_threads"] >= 1


def test_the_cpu_model_is_read_from_cpuinfo(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Example CPU @ 3.00GHz \nflags\t\t: fpu\n")
    assert provenance._cpuinfo_model(cpuinfo) == "Example CPU @ 3.00GHz"
    cpuinfo.write_text("processor\t: 0\nCPU part\t: 0xd0c\n")  # an ARM machine: no model name
    assert provenance._cpuinfo_model(cpuinfo) is None
    assert provenance._cpuinfo_model(tmp_path / "absent") is None


def test_diff_ignores_the_commit_and_the_machine(tmp_path, capsys):
    here, there = tmp_path / "here", tmp_path / "there"
    runner.run(load(CONFIG_DIR / "table3.toml", overrides=TINY), here)
    shutil.copytree(here, there)
    path = there / "table3.provenance.json"
    record = json.loads(path.read_text())
    record |= {"git_commit": "0" * 40, "git_dirty": True, "git_dirty_files": 1, "git_dirty_paths": ["a.py"]}
    record["machine"] |= {"cpu_model": "Another CPU", "cpu_count": 64, "platform": "Other-1.0"}
    record["linear_algebra"]["runtime"] = [{"internal_api": "mkl", "architecture": "Zen", "num_threads": 64}]
    path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    assert main(["diff", str(here), str(there), "--configs-from-results"]) == 0, capsys.readouterr()


def _record(commit: str, dirty_files: int = 0, cpu: str = "Example CPU") -> dict:
    return {
        "config_sha256": "c" * 64,
        "git_commit": commit,
        "git_dirty": dirty_files > 0,
        "git_dirty_files": dirty_files,
        "git_unavailable": None,
        "machine": {"python": "3.11.7", "platform": "Linux-6", "processor": "x86_64", "cpu_model": cpu, "cpu_count": 8},
        "linear_algebra": {
            "blas": {"name": "scipy-openblas", "version": "0.3.31", "build_config": None},
            "lapack": {"name": "scipy-openblas", "version": "0.3.31", "build_config": None},
            "numpy_simd": {"baseline": ["X86_V2"], "found": ["X86_V3"]},
            "runtime": [
                {
                    "internal_api": "openblas",
                    "version": "0.3.31",
                    "architecture": "SkylakeX",
                    "threading_layer": "pthreads",
                    "num_threads": 8,
                }
            ],
            "runtime_unavailable": None,
        },
        "packages": {"numpy": "2.4.6"},
        "environment": {"differs_from_lock": {}},
        "backend": "compiled",
    }


def _environment(folder: Path, records: dict[str, dict]) -> str:
    for name, record in records.items():
        (folder / f"{name}.provenance.json").write_text(json.dumps(record))
    # The section reads only each experiment's name; its provenance comes from the folder.
    return environment_section(ReportContext(folder, folder), [SimpleNamespace(name=name) for name in records])


def test_the_report_names_the_commit_cpu_and_blas(tmp_path):
    text = _environment(tmp_path, {"table3": _record("a" * 40), "fig4": _record("a" * 40)})
    assert "- Commit: `aaaaaaaaaaaa`." in text and "differs" not in text
    assert "- Machine: Example CPU, 8 logical cores; Linux-6." in text
    assert "numpy built with scipy-openblas 0.3.31; running openblas 0.3.31 with SkylakeX kernels on 8 threads" in text
    assert "Python 3.11.7, numpy 2.4.6" in text


def test_the_report_lists_differing_commits_and_machines(tmp_path):
    records = {"table3": _record("a" * 40), "fig4": _record("b" * 40, dirty_files=3), "noise": _record("a" * 40)}
    records["noise"]["machine"]["cpu_model"] = "Other CPU"
    text = _environment(tmp_path, records)
    assert "- Commit differs between the result sets:" in text
    assert "  - `aaaaaaaaaaaa`: `table3`, `noise`." in text and "  - `bbbbbbbbbbbb` (dirty: 3 files): `fig4`." in text
    assert "- Machine differs between the result sets:" in text and "  - Other CPU, 8 logical cores" in text


def test_the_report_reads_records_without_the_new_fields(tmp_path):
    old = _record("a" * 40, dirty_files=1)
    for key in ("git_dirty_files", "git_unavailable", "linear_algebra"):
        del old[key]
    del old["machine"]["cpu_model"]
    missing = {**_record(None), "git_unavailable": "git is not installed"}
    text = _environment(tmp_path, {"table3": old, "fig4": missing})
    assert "`aaaaaaaaaaaa` (dirty): `table3`" in text and "not recorded (git is not installed): `fig4`" in text
    assert "x86_64, model not recorded" in text and "not recorded: `table3`" in text


@needs_git
def test_every_committed_result_set_was_made_from_a_clean_commit_of_this_repository():
    """No committed result comes from uncommitted code: each set names a commit in this history and read no dirty
    file (the CI's `diff --strict` refuses such a set too, on either side)."""
    records = sorted((ROOT / "results").glob("*.provenance.json"))
    assert records
    for path in records:
        record = json.loads(path.read_text())
        assert record["git_commit"], f"{path.name} names no commit: {record.get('git_unavailable')}"
        assert record.get("git_dirty_read", record.get("git_dirty_paths")) == [], f"{path.name} read dirty files"
        assert not record["git_dirty"], f"{path.name} was made from a dirty tree"
        if _git(ROOT, "rev-parse", "--is-shallow-repository") == "false":  # a shallow clone lacks older commits
            found = subprocess.run(["git", "cat-file", "-e", f"{record['git_commit']}^{{commit}}"], cwd=ROOT)
            assert found.returncode == 0, f"{path.name} names {record['git_commit']}, not a commit of this history"
