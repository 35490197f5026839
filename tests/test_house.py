"""The shape of the suite: one `rigidbench` namespace; the report reads files and runs nothing; the core needs no
extra."""

import ast
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import rigidbench
from rigidbench.experiments.kinds import KINDS

ROOT = Path(__file__).resolve().parents[1]

RUNS_EXPERIMENTS = tuple(f"rigidbench.experiments.{m}" for m in ("runner", "trials", "scenes", "frontends"))


def _modules_after_importing(*modules: str) -> set[str]:
    code = f"import sys, {', '.join(modules)}; print(' '.join(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return set(result.stdout.split())


def test_the_report_and_the_figures_import_nothing_that_runs_an_experiment():
    reporters = [f"{kind.package}.report" for kind in KINDS.values()]
    loaded = _modules_after_importing("rigidbench.experiments.report", *reporters)
    running = {m for m in loaded if m.startswith(RUNS_EXPERIMENTS) or m.endswith(".run")}
    assert not running, f"the report imports {sorted(running)}"


def test_the_command_line_lists_and_checks_without_the_experiments_extra():
    # pandas, matplotlib and tqdm belong to the 'experiments' extra: list and check must not need them.
    loaded = _modules_after_importing("rigidbench.experiments.cli", "rigidbench.estimators.checks")
    assert not {"pandas", "matplotlib", "tqdm"} & loaded


DECOY = "raise ImportError('the decoy {name} package was imported')\n"


def test_a_projects_own_estimators_and_experiments_do_not_shadow_the_suite(tmp_path):
    # A user's project with folders of these generic names, run from its folder as `python -c` and pytest do.
    for name in ("estimators", "experiments"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(DECOY.format(name=name))
    code = "from rigidbench import estimators, experiments; print(estimators.__file__, experiments.__file__)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    suite = Path(rigidbench.estimators.__file__).resolve().parents[1]
    assert all(Path(f).resolve().is_relative_to(suite) for f in result.stdout.split()), result.stdout
    listed = subprocess.run(
        [Path(sys.executable).with_name("rigidbench"), "list"], capture_output=True, text=True, cwd=tmp_path
    )
    assert listed.returncode == 0 and "\ndq " in "\n" + listed.stdout, listed.stderr


def test_the_installed_suite_is_importable_only_as_rigidbench(tmp_path):
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    for name in ("estimators", "experiments"):
        result = subprocess.run(
            [sys.executable, "-c", f"import {name}"], capture_output=True, text=True, cwd=tmp_path, env=env
        )
        assert result.returncode != 0 and f"No module named '{name}'" in result.stderr, result.stderr
    # What the distribution installs: one top-level package, and (from a wheel) only modules inside it.
    assert metadata.distribution("rigidbench").read_text("top_level.txt").split() == ["rigidbench"]
    files = [str(f) for f in metadata.files("rigidbench") or [] if f.suffix == ".py" and "__editable__" not in str(f)]
    assert all(f.startswith("rigidbench/") for f in files), files


EXPERIMENTS = ROOT / "experiments"
KINDS_PACKAGE = "rigidbench.experiments.kinds"
SHARED_SCIENCE = ("table3", "first_order")
"""The packages of the science several kinds share (docs/design.md, Sec. 11): they serve the kinds and import none."""


def _module_name(path: Path) -> str:
    """The import name of a module file of either package (`estimators/a/b.py` -> `rigidbench.estimators.a.b`)."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(("rigidbench", *(parts[:-1] if parts[-1] == "__init__" else parts)))


def imported_modules(source: str, module: str, is_package: bool, known: frozenset[str] | None = None) -> set[str]:
    """Every module an import statement of `source` (the text of `module`) can load, relative imports resolved:
    `from a import b` may load a and a.b. Given `known` (the suite's modules), the one module each name is taken
    from: a.b where that is a module, else a."""
    package = module if is_package else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            target = ".".join([*base, *([node.module] if node.module else [])])
            names = {f"{target}.{alias.name}" for alias in node.names}
            out |= {target, *names} if known is None else {n if n in known else target for n in names}
    return out


def _suite_modules() -> dict[str, Path]:
    """Every module of both packages by its import name."""
    modules = {}
    for folder in ("estimators", "experiments"):
        modules |= {_module_name(path): path for path in (ROOT / folder).rglob("*.py")}
    return modules


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan's algorithm, without recursion)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    for root in sorted(graph):
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(sorted(graph[root])))]
        while work:
            node, successors = work[-1]
            for successor in successors:
                if successor not in index:
                    index[successor] = low[successor] = len(index)
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(sorted(graph[successor]))))
                    break
                if successor in on_stack:
                    low[node] = min(low[node], index[successor])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = [stack.pop()]
                    while component[-1] != node:
                        component.append(stack.pop())
                    on_stack.difference_update(component)
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def test_the_circle_finder_finds_circles():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "e"}, "e": {"d"}, "f": set()}
    assert sorted(circles(graph)) == [["a", "b", "c"], ["d", "e"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_the_modules_import_each_other_without_a_circle():
    # Without a circle the house draws as floors, every arrow pointing down: each module reads from those below.
    # Lazy imports inside functions count too; an importlib call by name (kinds, entry points) is no arrow.
    modules = _suite_modules()
    known = frozenset(modules)
    graph = {
        name: imported_modules(path.read_text(), name, path.name == "__init__.py", known) & known - {name}
        for name, path in modules.items()
    }
    assert len(graph) > 90 and sum(map(len, graph.values())) > 300  # the reader found the imports
    assert circles(graph) == []


KIND_PACKAGES = frozenset(p.parent.name for p in (EXPERIMENTS / "kinds").glob("*/__init__.py"))


def _kind_of(module: str) -> str | None:
    """The kind package a module name lies in (rigidbench.experiments.kinds.<kind>...), else None (a name the
    registry itself defines, such as `Kind`, is no kind)."""
    parts = module.split(".")
    inside = module.startswith(KINDS_PACKAGE + ".") and parts[3] in KIND_PACKAGES
    return parts[3] if inside else None


def _imports(path: Path) -> set[str]:
    return imported_modules(path.read_text(), _module_name(path), path.name == "__init__.py")


def test_the_import_reader_resolves_relative_imports_into_kinds():
    source = "from ..noise import prediction\nfrom ... import scenes\nfrom . import Kind\nimport numpy\n"
    found = imported_modules(source, f"{KINDS_PACKAGE}.mixed.run", is_package=False)
    assert f"{KINDS_PACKAGE}.noise.prediction" in found and "numpy" in found
    assert {_kind_of(m) for m in found} == {"noise", "mixed", None}
    assert _kind_of(f"{KINDS_PACKAGE}.montecarlo") == "montecarlo" and _kind_of(f"{KINDS_PACKAGE}.Kind") is None


def test_no_kind_imports_another_kind():
    assert len(KIND_PACKAGES) == len(KINDS), KIND_PACKAGES
    leaning = {}
    for kind in sorted(KIND_PACKAGES):
        for path in sorted((EXPERIMENTS / "kinds" / kind).rglob("*.py")):
            others = {m for m in _imports(path) if _kind_of(m) not in (None, kind)}
            if others:
                leaning[str(path.relative_to(ROOT))] = sorted(others)
    assert not leaning, leaning


def test_the_shared_science_imports_no_kind():
    paths = [p for package in SHARED_SCIENCE for p in sorted((EXPERIMENTS / package).rglob("*.py"))]
    assert len(paths) > len(SHARED_SCIENCE)
    leaning = {str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m.startswith(KINDS_PACKAGE)) for p in paths}
    assert not any(leaning.values()), leaning
