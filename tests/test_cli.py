"""The `rigidbench` command line, including plugins installed as separate packages."""

import argparse
import contextlib
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from copies import install_example_plugin

from rigidbench.estimators.registry import builtin_names
from rigidbench.experiments import cli
from rigidbench.experiments.cli import UnknownEstimatorError, main
from rigidbench.experiments.paths import CONFIG_DIR

ROOT = Path(__file__).resolve().parents[1]
BUILT_INS = builtin_names()


def _rigidbench(*args, pythonpath=None):
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "rigidbench.experiments.cli", *args], capture_output=True, text=True, env=env, cwd=ROOT
    )


def test_list_shows_the_five_built_ins(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in BUILT_INS:
        assert f"\n{name} " in "\n" + out
    assert "Walker" in out and "Umeyama" in out


@pytest.mark.parametrize("name", BUILT_INS)
def test_check_passes_for_each_built_in(capsys, name):
    assert main(["check", name]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and f"PASS {name} check_exact_on_noise_free_points" in out


def test_check_unknown_name_says_what_exists(capsys):
    assert main(["check", "nope"]) == 2
    assert "available: arun-svd" in capsys.readouterr().err


def _fake_distribution(site: Path, name: str, module_source: str, entry_points: str) -> None:
    """Write an installed distribution (dist-info with entry points) and its module into `site`."""
    dist_info = site / f"{name}-0.1.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (dist_info / "entry_points.txt").write_text(f"[rigidbench.estimators]\n{entry_points}\n")
    (site / f"{name}.py").write_text(textwrap.dedent(module_source))


def test_a_user_error_without_pandas_is_a_message_not_a_traceback():
    # The core install has no pandas: telling a user error from a bug must not import what needs it.
    code = "import sys; sys.modules['pandas'] = None; from rigidbench.experiments.cli import main; "
    code += "sys.exit(main(['check', 'arun_svd']))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    assert "did you mean 'arun-svd'" in result.stderr and "Traceback" not in result.stderr


def test_a_reader_that_stopped_early_ends_the_listing_quietly():
    # `rigidbench list | head -c 0`: the pipe's reading end is closed before anything is written.
    read_end, write_end = os.pipe()
    os.close(read_end)
    listing = subprocess.run(
        [Path(sys.executable).with_name("rigidbench"), "list"], stdout=write_end, stderr=subprocess.PIPE, text=True
    )
    os.close(write_end)
    assert listing.returncode == 141 and "Traceback" not in listing.stderr, listing.stderr


def test_check_fails_for_a_wrong_plugin(tmp_path):
    _fake_distribution(
        tmp_path,
        "wrong_plugin",
        '''
        import numpy as np

        def identity(model_points, measured_points, **_):
            """Always returns the identity."""
            return np.broadcast_to(np.eye(4), model_points.shape[:-2] + (4, 4)).copy()
        identity.reference = "none"
    ''',
        "always-identity = wrong_plugin:identity",
    )
    result = _rigidbench("check", "always-identity", pythonpath=tmp_path)
    assert result.returncode == 1
    assert "FAIL always-identity check_exact_on_noise_free_points" in result.stdout
    assert "check(s) failed" in result.stderr and "check_minimises_point_cost" in result.stderr


def test_broken_plugin_gives_one_warning(tmp_path):
    _fake_distribution(tmp_path, "broken_plugin", "import not_a_module_anywhere\n", "broken = broken_plugin:fit")
    result = _rigidbench("list", pythonpath=tmp_path)
    assert result.returncode == 0
    assert result.stderr.count("skipping estimator plugin") == 1 and "'broken'" in result.stderr
    assert "dq " in result.stdout


def test_separately_installed_package_is_listed_and_checked(tmp_path):
    # Install the example plugin with pip into its own folder: nothing in this repository changes.
    site = tmp_path / "site"
    install_example_plugin(site)
    listed = _rigidbench("list", pythonpath=site)
    assert listed.returncode == 0, listed.stderr
    assert "kabsch-example" in listed.stdout and "Kabsch" in listed.stdout
    assert "package rigidbench-example-plugin" in listed.stdout
    checked = _rigidbench("check", "kabsch-example", pythonpath=site)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "PASS kabsch-example check_rejects_directions" in checked.stdout


def test_list_shows_the_peer_plugins(capsys):
    # open3d, scipy and evo are installed in the test environment, so all three peers are registered.
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("open3d-umeyama", "scipy-kabsch", "evo-umeyama"):
        assert f"\n{name} " in "\n" + out
    assert "entry point 'open3d-umeyama' = rigidbench.estimators.peers:Open3DUmeyama (package rigidbench)" in out


@pytest.mark.parametrize("name", ["open3d-umeyama", "scipy-kabsch", "evo-umeyama"])
def test_check_passes_for_each_peer(capsys, name):
    assert main(["check", name]) == 0
    assert "FAIL" not in capsys.readouterr().out


# --- user errors, bugs and unusable output paths -------------------------------------------------------------

TABLE3 = ROOT / "experiments" / "configs" / "table3.toml"


@pytest.fixture
def no_cells(monkeypatch):
    """Fails the test if any cell is computed: the command must refuse first."""
    from rigidbench.experiments import runner

    monkeypatch.setattr(runner, "tables", lambda *_, **__: pytest.fail("a cell was computed before the refusal"))


@contextlib.contextmanager
def read_only(folder: Path) -> Iterator[None]:
    """`folder` made unwritable: by its mode, and where that does not bind (root) by the immutable attribute."""
    folder.chmod(0o555)
    immutable = False
    try:
        if os.access(folder, os.W_OK):  # root: modes do not bind
            immutable = (
                shutil.which("chattr") is not None
                and subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode == 0
            )
            if not immutable:
                pytest.skip("cannot make a folder read-only here (root, without chattr +i)")
        yield
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(0o755)


def test_an_unknown_estimator_is_a_named_key_error(tmp_path, capsys):
    assert issubclass(UnknownEstimatorError, KeyError)  # what callers that caught the registry's KeyError see
    assert main(["evaluate", "nope", "--out", str(tmp_path / "out")]) == 2
    assert "no estimator named 'nope'; available: arun-svd" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("error", [KeyError("a bug"), ValueError("a bug"), TypeError("a bug")], ids=repr)
def test_a_bug_in_the_code_keeps_its_traceback(error, tmp_path, monkeypatch):
    # Not a user error: main lets it through, so the interpreter prints the traceback and exits 1.
    from rigidbench.experiments import runner

    def buggy(*_, **__):
        raise error

    monkeypatch.setattr(runner, "run", buggy)
    with pytest.raises(type(error), match="a bug"):
        main(["run", str(TABLE3), "--out", str(tmp_path / "out")])


def test_a_bug_exits_1_with_a_traceback_from_the_command_line(tmp_path):
    code = (
        "import sys; from rigidbench.experiments import cli, runner; "
        "runner.run = lambda *_, **__: {}['not a user error']; sys.exit(cli.main(sys.argv[1:]))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, "run", str(TABLE3), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert result.returncode == 1
    assert "Traceback" in result.stderr and "KeyError: 'not a user error'" in result.stderr


@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_an_unwritable_out_is_refused_before_any_cell(command, no_cells, capsys):
    given = [str(TABLE3)] if command == "run" else []
    assert main([command, *given, "--out", "/proc/x"]) == 2
    assert "--out /proc/x cannot be written (No such file or directory)" in capsys.readouterr().err


def test_an_unwritable_paper_folder_is_refused_before_any_cell(tmp_path, no_cells, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--paper", "/proc/x"]) == 2
    assert "--paper /proc/x cannot be written" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # the probe removes the folders it made


def test_a_read_only_out_is_refused_before_any_cell(tmp_path, no_cells, capsys):
    (tmp_path / "locked").mkdir()
    with read_only(tmp_path / "locked"):
        assert main(["run", str(TABLE3), "--out", str(tmp_path / "locked" / "out")]) == 2
    assert f"--out {tmp_path / 'locked' / 'out'} cannot be written" in capsys.readouterr().err


@pytest.mark.parametrize("resume", [False, True], ids=["fresh", "resume"])
def test_a_read_only_cell_folder_inside_a_writable_out_is_refused_before_any_cell(resume, tmp_path, no_cells, capsys):
    from rigidbench.experiments import config, runner
    from rigidbench.experiments.cellstore import CellStore

    experiment = config.load(TABLE3)
    store = CellStore(tmp_path / "out", experiment, runner.estimator_names(experiment))
    store.folder.mkdir(parents=True)
    with read_only(store.folder):
        code = main(["run", str(TABLE3), "--out", str(tmp_path / "out"), *(["--resume"] if resume else [])])
    assert code == 2
    assert f"the cell folder {store.folder} cannot be written" in capsys.readouterr().err


def test_a_folder_where_a_result_file_goes_is_refused_before_any_cell(tmp_path, no_cells, capsys):
    (tmp_path / "out" / "table3_limits.csv").mkdir(parents=True)
    assert main(["run", str(TABLE3), "--out", str(tmp_path / "out")]) == 2
    assert "holds a folder table3_limits.csv where a result file is written" in capsys.readouterr().err


def test_report_into_an_unwritable_folder_is_a_user_error(tmp_path, capsys):
    assert main(["report", "--out", "/proc/x/report.md"]) == 2
    assert "the report's folder (for report.md) /proc/x cannot be written" in capsys.readouterr().err
    (tmp_path / "paper").mkdir()
    with read_only(tmp_path / "paper"):
        assert main(["report", "--out", str(tmp_path / "paper" / "report.md")]) == 2
    assert f"{tmp_path / 'paper'} cannot be written" in capsys.readouterr().err
    assert list((tmp_path / "paper").iterdir()) == []


def test_bench_report_into_an_unwritable_folder_is_a_user_error(tmp_path, capsys):
    (tmp_path / "bench.json").write_text("{}")
    assert main(["bench-report", str(tmp_path / "bench.json"), "--out", "/proc/x/benchmarks.md"]) == 2
    assert "--out /proc/x/benchmarks.md: its folder /proc/x cannot be written" in capsys.readouterr().err
    assert main(["bench-report", str(tmp_path / "bench.json"), "--out", str(tmp_path / "b.md")]) == 2
    assert f"{tmp_path / 'bench.json'} lacks what the benchmark tables need" in capsys.readouterr().err


def test_an_unreachable_scheduler_fails_fast_with_a_named_error(tmp_path, no_cells, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("DASK_TEMPORARY_DIRECTORY", str(tmp_path))
    started = time.monotonic()
    code = main(["run", str(TABLE3), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"])
    assert time.monotonic() - started < 10
    err = capsys.readouterr().err
    assert code == 2 and "no Dask scheduler reachable at --scheduler tcp://127.0.0.1:9" in err
    assert "Traceback" not in err


def test_workers_must_be_a_positive_count(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["run", str(TABLE3), "--workers", "0"])
    assert exited.value.code == 2 and "at least 1" in capsys.readouterr().err


def test_evaluate_help_shows_the_default_estimators_and_configs(capsys):
    from rigidbench.experiments.evaluate import AGAINST, CONFIGS

    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    shown = "".join(capsys.readouterr().out.split())  # argparse wraps the help, also at hyphens
    assert f"(default:{','.join(AGAINST)})" in shown and f"(default:{','.join(CONFIGS)}:" in shown
    assert "evaluate.AGAINST" not in shown and "evaluate.CONFIGS" not in shown


def test_a_card_without_the_separate_solve_says_nothing_about_it(tmp_path):
    # Against dq alone, faugeras-hebert does not run: no sentence, column or summary about it, no empty counts.
    from rigidbench.experiments.evaluate import evaluate

    configs = tmp_path / "configs"
    configs.mkdir()
    text = (CONFIG_DIR / "mixed.toml").read_text()
    text = text.replace("sizes = [3, 5, 10]", "sizes = [3]").replace("trials = 200", "trials = 20")
    text = text.replace("direction_counts = [3, 6, 12]", "direction_counts = [3]")
    text = re.sub(r"(?m)^direction_weights = .*$", "direction_weights = [1.0, 10000.0]", text)
    text = text.replace("prediction_draws = 40000", "prediction_draws = 400")
    (configs / "mixed.toml").write_text(text)
    out = tmp_path / "evaluation"
    evaluate("arun-svd", out, against=("dq",), configs=("mixed",), config_dir=configs, committed=tmp_path / "none")
    card = (out / "paper" / "report.md").read_text()
    assert "## Points and directions" in card and "- **Directions" in card  # the section, with dq's verdicts
    assert "faugeras-hebert" not in card.lower() and "separate solve" not in card
    assert "0 of 0" not in card and not re.search(r"\bnan\b", card, re.IGNORECASE)


CODE_SYMBOL = re.compile(r"\b[a-z_][a-z0-9_]*\.[A-Z][A-Z0-9_]*\b")  # module.CONSTANT: means nothing to a user


def _helps(command: argparse.ArgumentParser, path: str) -> Iterator[tuple[str, str | None]]:
    """(where, help) for every argument of `command` and of its subcommands, but -h."""
    for action in command._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = action.option_strings[-1] if action.option_strings else action.metavar or action.dest
        yield f"{path} {name}", action.help
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:  # each subcommand's line in the top-level help
                yield f"{path} {choice.dest} (its summary)", choice.help
            for name, subcommand in action.choices.items():
                yield from _helps(subcommand, f"{path} {name}")


def test_every_argument_has_help_a_user_can_read():
    helps = dict(_helps(cli.parser(), "rigidbench"))
    assert {"rigidbench run config", "rigidbench bench-compare --band", "rigidbench check NAME"} <= set(helps)
    missing = [where for where, text in helps.items() if not (text or "").strip()]
    assert not missing, f"arguments without help: {missing}"
    symbols = {where: CODE_SYMBOL.findall(text) for where, text in helps.items() if CODE_SYMBOL.search(text)}
    assert not symbols, f"help naming code symbols: {symbols}"


def test_bench_compare_help_states_the_band_the_code_uses():
    from rigidbench.experiments import benchmarks

    band = dict(_helps(cli.parser(), "rigidbench"))["rigidbench bench-compare --band"]
    assert f"default: {benchmarks.NOISE_BAND}, that is {benchmarks.NOISE_BAND:.0%}" in band % {}
