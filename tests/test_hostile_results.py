"""A results folder is data, handed around (CI artifacts, a colleague's run): nothing in it runs when read, and no
path in it makes rigidbench write, move or delete anything outside --out (experiments/cellstore.py,
experiments/atomic.py; docs/design.md, Secs. 12 and 16)."""

import dataclasses
import hashlib
import json
import math
import os
import pickle
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from copies import copy_packages

from rigidbench.estimators.registry import REGISTRY
from rigidbench.experiments import atomic, config, runner
from rigidbench.experiments.cellstore import STORE, CellFormatError, CellStore, round_trip
from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR
from rigidbench.experiments.diff import published_by_this_code
from rigidbench.experiments.kinds import KINDS

NAMES = ["dq", "arun-svd"]
SIZES = (5, 10)  # two cells: one damaged, one resumed
DEAD_PID = 999_999_999  # above any pid_max: the owner of a staging folder that is no longer running


def _tiny_config(folder: Path, seed: int = 1991) -> Path:
    """table3.toml shrunk to two one-second cells, as a file the command line can run."""
    text = (CONFIG_DIR / "table3.toml").read_text()
    for pattern, replacement in [
        (r"^seed = 1991$", f"seed = {seed}"),
        (r"^estimators = .*$", f"estimators = {json.dumps(NAMES)}"),
        (r"^sizes = .*$", f"sizes = {list(SIZES)}"),
        (r"^point_sets = 25$", "point_sets = 2"),
        (r"^noise_draws = 20$", "noise_draws = 2"),
    ]:
        text, count = re.subn(pattern, replacement, text, flags=re.MULTILINE)
        assert count == 1, f"table3.toml has no line {pattern}"
    path = folder / "table3.toml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


class Gadget:
    """A pickle that, when loaded, creates the folder `marker`: what `os.system` would do, visibly."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.mkdir, (str(self.marker),)


def _tree(root: Path, skip: Path) -> dict[str, str]:
    """Every entry under `root` except `skip`: a file's sha256, a link's target, 'folder' for a folder."""
    found = {}
    for folder, subfolders, files in os.walk(root):
        here = Path(folder)
        subfolders[:] = [s for s in subfolders if here / s != skip]
        for name in subfolders + files:
            path = here / name
            if path == skip:
                continue
            if path.is_symlink():
                found[str(path)] = "link to " + os.readlink(path)
            elif path.is_dir():
                found[str(path)] = "folder"
            else:
                found[str(path)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


@dataclasses.dataclass
class Hostile:
    out: Path
    outside: Path
    marker: Path
    experiment: config.Experiment
    path: Path  # the config file

    def outside_state(self) -> dict[str, str]:
        return _tree(self.out.parent, skip=self.out)


def _hostile(tmp_path: Path) -> Hostile:
    """A results folder holding everything a hostile one could: a pickle gadget where each cell would be (and
    beside it in the old format), stale staging folders whose manifests name `../victim`, an absolute path, a
    nested path through a link out of --out and a link, a staging folder that is a link out of --out, and a
    result file that is a link to a file outside."""
    path = _tiny_config(tmp_path / "configs")
    experiment = config.load(path)
    out, outside, marker = tmp_path / "out", tmp_path / "outside", tmp_path / "pwned"
    outside.mkdir()
    (tmp_path / "victim").write_text("precious\n")
    (outside / "abs-victim").write_text("precious\n")
    (outside / "secret.csv").write_text("precious\n")
    store = CellStore(out, experiment, NAMES)
    for key in KINDS[experiment.kind].run_module().cells(experiment, NAMES):
        cell = store._path(key)
        cell.parent.mkdir(parents=True, exist_ok=True)
        cell.write_bytes(pickle.dumps(Gadget(marker)))
        cell.with_suffix(".pkl").write_bytes(pickle.dumps(Gadget(marker)))

    staging = out / f"{atomic.STAGING_PREFIX}{DEAD_PID}-aaaaaaaaaaaa"
    (staging / "nested").mkdir(parents=True)
    (staging / "nested" / "owned").write_text("hostile\n")
    (out / "victim").write_text("hostile\n")  # what `../victim` in the staging folder names
    (outside / "linked").mkdir()
    (out / "nested").symlink_to(outside / "linked")  # `nested/owned` would land outside through it
    (staging / "evil.csv").symlink_to(outside / "secret.csv")
    names = ["../victim", str(outside / "abs-victim"), "nested/owned", "evil.csv", "bad\0name"]
    (staging / atomic.MANIFEST).write_text(json.dumps({"files": names}))

    elsewhere = outside / "staging-target"
    elsewhere.mkdir()
    (elsewhere / "taken.csv").write_text("precious\n")
    (elsewhere / atomic.MANIFEST).write_text(json.dumps({"files": ["taken.csv"]}))
    (out / f"{atomic.STAGING_PREFIX}{DEAD_PID}-bbbbbbbbbbbb").symlink_to(elsewhere)

    (out / "table3.csv").symlink_to(outside / "secret.csv")
    return Hostile(out, outside, marker, experiment, path)


@pytest.mark.parametrize("resume", [False, True], ids=["fresh", "resume"])
@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_a_hostile_results_folder_runs_nothing_and_changes_nothing_outside(
    command, resume, tmp_path, monkeypatch, capsys
):
    hostile = _hostile(tmp_path)
    before = hostile.outside_state()
    resuming = ["--resume"] if resume else []
    if command == "run":
        code = main(["run", str(hostile.path), "--out", str(hostile.out), *resuming])
    else:  # `rigidbench reproduce` with the tiny config as the only one, and the report into --out
        monkeypatch.setattr(runner, "all_configs", lambda _: [hostile.experiment])
        code = main(["reproduce", "--out", str(hostile.out), "--paper", str(hostile.out / "paper"), *resuming])
    err = capsys.readouterr().err
    assert code == 0, err
    assert not hostile.marker.exists(), "a stored cell was unpickled"
    assert hostile.outside_state() == before
    assert (hostile.out / "table3.csv").is_file() and not (hostile.out / "table3.csv").is_symlink()
    assert "../victim" in err and "not a plain file name" in err and "not a staging folder" in err
    if resume:
        assert "stored cell (5,)" in err and "is recomputed: it is not a JSON cell record" in err
    assert not (hostile.out / STORE).exists()


@pytest.mark.parametrize("level", [1, 2, 3], ids=["store", "experiment", "config"])
@pytest.mark.parametrize("command", ["run", "reproduce"])
def test_cell_folders_that_are_links_out_of_out_are_refused_before_any_cell(
    command, level, tmp_path, monkeypatch, capsys
):
    path = _tiny_config(tmp_path / "configs")
    experiment = config.load(path)
    out, outside = tmp_path / "out", tmp_path / "outside"
    store = CellStore(out, experiment, NAMES)
    link = [store.folder, *store.folder.parents][3 - level]
    (outside / "kept").mkdir(parents=True)
    (outside / "kept" / "file").write_text("precious\n")
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(outside)
    before = _tree(tmp_path, skip=out)
    monkeypatch.setattr(runner, "tables", lambda *_, **__: pytest.fail("a cell was computed"))
    if command == "run":
        code = main(["run", str(path), "--out", str(out)])
    else:
        monkeypatch.setattr(runner, "all_configs", lambda _: [experiment])
        code = main(["reproduce", "--out", str(out), "--resume"])
    assert code == 2
    assert f"{link} is a symbolic link" in capsys.readouterr().err
    assert _tree(tmp_path, skip=out) == before and link.is_symlink()


def test_clear_never_deletes_through_a_link(tmp_path):
    experiment = config.load(_tiny_config(tmp_path / "configs"))
    outside = tmp_path / "outside"
    (outside / experiment.name).mkdir(parents=True)
    (outside / experiment.name / "file").write_text("precious\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / STORE).symlink_to(outside)
    CellStore(tmp_path / "out", experiment, NAMES).clear()
    assert (outside / experiment.name / "file").read_text() == "precious\n"


# --- staging manifests ---------------------------------------------------------------------------------------


def _staging(folder: Path, names: list, files: dict[str, str]) -> Path:
    staging = folder / f"{atomic.STAGING_PREFIX}{DEAD_PID}-cccccccccccc"
    staging.mkdir(parents=True)
    for name, text in files.items():
        (staging / name).write_text(text)
    (staging / atomic.MANIFEST).write_text(json.dumps({"files": names}))
    return staging


@pytest.mark.parametrize("name", ["../victim", "/absolute/victim", "sub/victim", "..", ".", "", "a\0b", 7, None])
def test_recover_moves_only_plain_names_of_its_own_folder(name, tmp_path, capsys):
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    (tmp_path / "victim").write_text("precious\n")
    staging = _staging(out, [name, "kept.csv"], {"kept.csv": "new\n"})
    (staging / "sub").mkdir()
    (staging / "sub" / "victim").write_text("hostile\n")
    (out / "victim").write_text("hostile\n")
    done = atomic.recover(out)
    assert done == [f"completed an interrupted publish of kept.csv in {out}"]
    assert (out / "kept.csv").read_text() == "new\n" and not staging.exists()
    assert (tmp_path / "victim").read_text() == "precious\n" and not (out / "sub" / "victim").exists()
    assert f"ignored {name!r} in the manifest of {staging}: not a plain file name" in capsys.readouterr().err


def test_recover_ignores_links_and_never_follows_a_staging_link(tmp_path, capsys):
    out, outside = tmp_path / "out", tmp_path / "outside"
    outside.mkdir()
    (outside / "secret").write_text("precious\n")
    staging = _staging(out, ["link.csv"], {})
    (staging / "link.csv").symlink_to(outside / "secret")
    elsewhere = outside / "staging"
    _staging(elsewhere, ["taken.csv"], {"taken.csv": "precious\n"})
    linked = out / f"{atomic.STAGING_PREFIX}{DEAD_PID}-dddddddddddd"
    linked.symlink_to(next(elsewhere.iterdir()))
    before = _tree(outside, skip=out)
    atomic.recover(out)
    err = capsys.readouterr().err
    assert f"ignored {staging / 'link.csv'}: not a regular file" in err
    assert f"ignored {linked}: not a staging folder" in err
    assert _tree(outside, skip=out) == before and linked.is_symlink()
    assert not (out / "link.csv").exists() and not (out / "taken.csv").exists()


@pytest.mark.parametrize("manifest", ["[1, 2]", "{}", '{"files": "a.csv"}', "not json", "\udcff"])
def test_a_malformed_manifest_discards_its_staging_folder(manifest, tmp_path, capsys):
    out = tmp_path / "out"
    staging = _staging(out, [], {"a.csv": "new\n"})
    (staging / atomic.MANIFEST).write_bytes(manifest.encode("utf-8", "surrogateescape"))
    assert atomic.recover(out) == [f"discarded an unfinished staging folder {staging.name} in {out}"]
    assert not staging.exists() and not (out / "a.csv").exists()
    assert f"ignored the manifest of {staging}" in capsys.readouterr().err


def test_a_result_file_that_is_a_link_is_replaced_not_written_through(tmp_path):
    (tmp_path / "outside.csv").write_text("precious\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "a.csv").symlink_to(tmp_path / "outside.csv")
    atomic.publish(tmp_path / "out", {"a.csv": "new\n"})
    atomic.write_atomically(tmp_path / "out" / "a.csv", "newer\n")
    assert (tmp_path / "outside.csv").read_text() == "precious\n"
    assert (tmp_path / "out" / "a.csv").read_text() == "newer\n" and not (tmp_path / "out" / "a.csv").is_symlink()


# --- stored cells that do not belong to the run --------------------------------------------------------------


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> dict[str, bytes]:
    """The tiny table3 run uninterrupted: what every resumed run below must publish, byte for byte."""
    folder = tmp_path_factory.mktemp("fresh")
    experiment = config.load(_tiny_config(folder / "configs"))
    runner.run(experiment, folder / "out")
    return {name: (folder / "out" / name).read_bytes() for name in ("table3.csv", "table3_agreement.csv")}


def test_a_cell_round_trips_bit_for_bit_and_refuses_what_json_cannot_hold():
    values = [
        float("nan"),
        float("inf"),
        -float("inf"),
        -0.0,
        5e-324,
        0.1,
        1 / 3,
        np.float64(2.5e-300),
        np.int64(-7),
        2**70,
        np.bool_(True),
        False,
        None,
        "café",
        np.str_("x"),
    ]
    stored = round_trip({"sd": [{f"c{i}": value for i, value in enumerate(values)}]})["sd"][0]
    for i, value in enumerate(values):
        back = stored[f"c{i}"]
        assert type(back) is (type(value.item()) if isinstance(value, np.generic) else type(value))
        if isinstance(back, float):
            assert struct.pack("<d", back) == struct.pack("<d", value) or (math.isnan(back) and math.isnan(value))
        else:
            assert back == value
    for bad in (np.float32(0.1), [1.0], (1.0,), {"a": 1}, np.longdouble(1), object()):
        with pytest.raises(CellFormatError, match="a cell holds str, int, float, bool or None"):
            round_trip({"sd": [{"c": bad}]})


def _damage_record(change):
    def damage(path: Path, store: CellStore, tmp_path: Path) -> None:
        record = json.loads(path.read_text())
        change(record)
        path.write_text(json.dumps(record))

    return damage


def _wrong_columns(record: dict) -> None:
    for row in record["tables"]["sd"]:
        row["renamed"] = row.pop("sd_x")


def _wrong_type(record: dict) -> None:
    record["tables"]["sd"][0]["sd_x"] = [1.0]


def _linked(path: Path, store: CellStore, tmp_path: Path) -> None:
    path.unlink()
    path.symlink_to(tmp_path / "configs" / "table3.toml")  # a regular file elsewhere: never read


def _from_another_config(path: Path, store: CellStore, tmp_path: Path) -> None:
    other = config.load(_tiny_config(tmp_path / "other-configs", seed=7))
    other_store = CellStore(tmp_path / "other-out", other, NAMES)
    runner.tables(other, NAMES, store=other_store)
    shutil.copyfile(other_store._path((5,)), path)  # the same key's file, into this config's folder


DAMAGE = {
    "a pickled list": (lambda path, *_: path.write_bytes(pickle.dumps([1, 2, 3])), "it is not a JSON cell record"),
    "a JSON list": (lambda path, *_: path.write_text("[1, 2, 3]"), "it holds a JSON list, not a cell record"),
    "garbage": (lambda path, *_: path.write_bytes(b"\x00\xff garbage"), "it is not a JSON cell record"),
    "deep nesting": (lambda path, *_: path.write_text("[" * 100_000), "it is not a JSON cell record"),
    "no tables": (_damage_record(lambda record: record.pop("tables")), "it lacks tables"),
    "wrong columns": (_damage_record(_wrong_columns), "it has sd columns"),
    "a wrong type": (_damage_record(_wrong_type), "its sd column sd_x holds a list"),
    "another key": (_damage_record(lambda record: record.update(key=[10])), "it holds the cell [10]"),
    "another config": (_from_another_config, "it was made from another config"),
    "other code": (_damage_record(lambda record: record.update(code_sha256="0" * 64)), "it was made by other code"),
    "a link": (_linked, "it cannot be read (a symbolic link, not followed)"),
    "a folder": (lambda path, *_: (path.unlink(), path.mkdir()), "it cannot be read (Is a directory)"),
    "a FIFO": (lambda path, *_: (path.unlink(), os.mkfifo(path)), "it cannot be read (not a regular file)"),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_stored_cell_that_does_not_belong_to_the_run_is_recomputed(damage, fresh, tmp_path, capsys):
    path = _tiny_config(tmp_path / "configs")
    experiment, out = config.load(path), tmp_path / "out"
    store = CellStore(out, experiment, NAMES)
    runner.tables(experiment, NAMES, store=store)  # every cell stored, nothing published: an interrupted run
    damaging, message = DAMAGE[damage]
    damaging(store._path((5,)), store, tmp_path)
    assert main(["run", str(path), "--out", str(out), "--resume"]) == 0
    captured = capsys.readouterr()
    assert f"cells: 1 computed, {_cell_count(experiment) - 1} resumed" in captured.out
    assert f"table3: stored cell (5,) ({store._path((5,))}) is recomputed: {message}" in captured.err
    assert {name: (out / name).read_bytes() for name in fresh} == fresh


def _cell_count(experiment) -> int:
    return len(KINDS[experiment.kind].run_module().cells(experiment, NAMES))


def _another_dq_version(monkeypatch) -> None:
    """The dq estimator as another release would register it: the same package, another version."""
    dq = REGISTRY.get("dq")
    monkeypatch.setitem(REGISTRY._estimators, "dq", dataclasses.replace(dq, version=dq.version + ".other"))


def test_cells_of_another_estimator_version_are_recomputed(fresh, tmp_path, capsys, monkeypatch):
    path = _tiny_config(tmp_path / "configs")
    experiment, out = config.load(path), tmp_path / "out"
    runner.tables(experiment, NAMES, store=CellStore(out, experiment, NAMES))
    _another_dq_version(monkeypatch)
    assert main(["run", str(path), "--out", str(out), "--resume"]) == 0
    assert f"cells: {_cell_count(experiment)} computed, 0 resumed" in capsys.readouterr().out
    assert {name: (out / name).read_bytes() for name in fresh} == fresh


def test_a_published_set_of_another_estimator_version_is_not_skipped(tmp_path, capsys, monkeypatch):
    path = _tiny_config(tmp_path / "configs")
    experiment, out = config.load(path), tmp_path / "out"
    runner.run(experiment, out)
    assert published_by_this_code(out, experiment)  # the control: the same code and versions skip it
    _another_dq_version(monkeypatch)
    assert not published_by_this_code(out, experiment)
    assert main(["run", str(path), "--out", str(out), "--resume"]) == 0
    assert f"cells: {_cell_count(experiment)} computed, 0 resumed" in capsys.readouterr().out


CODE_HASH = "from rigidbench.experiments.cellstore import code_sha256; print(code_sha256())"


def test_the_code_hash_covers_every_file_of_the_packages_but_caches(tmp_path):
    # A copy of the packages, so that the test changes files of its own: a published table the code reads, a
    # config, and (not counted) a compiled cache.
    package = copy_packages(tmp_path)

    def code_hash() -> str:
        env = {**os.environ, "PYTHONPATH": str(tmp_path)}
        result = subprocess.run(
            [sys.executable, "-c", CODE_HASH], capture_output=True, text=True, cwd=tmp_path, env=env, check=True
        )
        return result.stdout.strip()

    original = code_hash()
    cache = package / "experiments" / "__pycache__"
    cache.mkdir()
    (cache / "kernel.nbi").write_bytes(b"compiled")
    assert code_hash() == original
    published = package / "experiments" / "published" / "table3.csv"
    published.write_text(published.read_text() + "\n")
    changed = code_hash()
    assert changed != original
    configs = package / "experiments" / "configs" / "noise.toml"
    configs.write_text(configs.read_text() + "\n")
    assert code_hash() not in (original, changed)
