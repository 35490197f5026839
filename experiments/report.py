"""The replication report, `paper/report.md`, and its figures, written from the result files alone.

`rigidbench report` (and `reproduce`, after running everything) reads the provenance of every result set in the
results folder, rebuilds each experiment's effective config from it and asks the experiment's kind for its figure
and its section (`kinds.Kind.report_module`). No experiment runs here and no number is typed by hand; the report
holds the experiments the folder has, and one line names the configs in the configs folder that it leaves out.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import check_writable_folder, publish
from .config import ConfigError, Experiment, all_configs
from .diff import recorded_experiments
from .figures import svg_text
from .kinds import KINDS
from .markdown import table as markdown_table
from .models import feeder
from .paths import CONFIG_DIR
from .report_context import ReportContext

REPORT = "report.md"
BENCHMARKS = "benchmarks.json"


def experiments_in(results_dir: Path) -> list[Experiment]:
    """The experiments whose whole result sets the folder holds (their effective configs, from the provenance), in
    the order of their kinds, then by name."""
    found = [
        e
        for e in recorded_experiments(results_dir)
        if all((Path(results_dir) / o.file).is_file() for o in e.outputs.values())
    ]
    order = list(KINDS)
    return sorted(found, key=lambda e: (order.index(e.kind), e.name))


def feeder_section(ctx: ReportContext) -> str:
    model = feeder()
    size = " x ".join(f"{v:g}" for v in np.ptp(model.vertices, axis=0))
    return "\n".join(
        [
            "## The Feeder stand-in",
            "",
            f"The paper's Feeder (its Fig. 3) has 32 vertices and measures 322 x 84 x 151 units; its geometry is not "
            f"published, so this suite uses a reconstruction: a 16-corner profile (base plate, stop block, sloped "
            f"chute, back wall with a mounting flange) extruded 84 units, with {len(model.vertices)} vertices, "
            f"{len(model.edges)} edges and {len(model.faces)} faces, size {size}, origin at a corner of its bounding "
            "box. The paper's counts of 50 surfaces and 48 edges cannot both hold for a closed polyhedron with 32 "
            "vertices (Euler's formula); the stand-in keeps the vertices, the edges and the size. See "
            "`experiments/models/feeder.py`.",
            "",
        ]
    )


def benchmarks_section(ctx: ReportContext) -> str:
    from . import benchmarks

    path = ctx.results_dir / BENCHMARKS
    if not path.is_file():  # the report's left-out line says so
        return ""
    frame, _ = benchmarks.load(path)
    table, met, checked = benchmarks.targets_table(frame)
    scale = benchmarks.scale_summary(path)  # absent from benchmark runs made before the scale benchmark
    return "\n".join(
        [
            "## Speed against peers",
            "",
            f"From `make bench` (pytest-benchmark, every estimator beside open3d, scipy and plain numpy in one run; "
            f"full tables in [{ctx.link('benchmarks.md')}]({ctx.link('benchmarks.md')})). {met} of {checked} "
            "target checks are met:",
            "",
            table,
            "",
            benchmarks.WHY,
            *([scale, ""] if scale else []),
        ]
    )


def which_estimator_section(ctx: ReportContext, experiments: list[Experiment]) -> str:
    """One table from every experiment's own summary rows (and the benchmarks), each with its evidence."""
    from . import benchmarks

    rows = benchmarks.summary_rows(ctx.results_dir / BENCHMARKS)
    for experiment in experiments:
        rows += KINDS[experiment.kind].report_module().summary(ctx, experiment)
    if not rows:
        return ""
    frame = pd.DataFrame(rows, columns=["situation", "use", "evidence (from the results above)"])
    return "\n".join(["## Which estimator when", "", markdown_table(frame), ""])


def environment_section(ctx: ReportContext, experiments: list[Experiment]) -> str:
    """Where the result sets were made: each fact once when every set shares it, else every distinct value with
    the sets that have it, so that a report mixing commits or machines says so."""
    records = {e.name: ctx.provenance(e.name) for e in experiments}
    lines = ["## Environment", "", "Each fact holds for every result set unless the sets are listed by value.", ""]
    for label, describe in ENVIRONMENT_FACTS:
        lines += _fact_lines(label, {name: describe(record) for name, record in records.items()})
    configs = ", ".join(f"`{name}` `{record['config_sha256'][:12]}`" for name, record in records.items())
    return "\n".join([*lines, f"- Config sha256: {configs}."] if records else lines) + "\n"


def _fact_lines(label: str, values: dict[str, str]) -> list[str]:
    """One line for a fact every set shares; a line per distinct value, naming its sets, where they differ."""
    sets: dict[str, list[str]] = {}
    for name, value in values.items():
        sets.setdefault(value, []).append(name)
    if len(sets) <= 1:
        return [f"- {label}: {value}." for value in sets]
    return [f"- {label} differs between the result sets:"] + [
        f"  - {value}: " + ", ".join(f"`{name}`" for name in names) + "." for value, names in sets.items()
    ]


def _commit(record: dict) -> str:
    commit = record.get("git_commit")
    if commit is None:
        return f"not recorded ({record.get('git_unavailable', 'no reason recorded')})"
    if not record.get("git_dirty"):
        return f"`{commit[:12]}`"
    count = record.get("git_dirty_files")  # absent from records made before it was counted
    if count is None:
        return f"`{commit[:12]}` (dirty)"
    return f"`{commit[:12]}` (dirty: {count} file{'' if count == 1 else 's'})"


def _machine(record: dict) -> str:
    machine = record["machine"]
    model = machine.get("cpu_model", f"{machine['processor']}, model not recorded")
    return f"{model}, {machine['cpu_count']} logical cores; {machine['platform']}"


def _linear_algebra(record: dict) -> str:
    found = record.get("linear_algebra")
    if found is None:
        return "not recorded"
    blas, lapack = (f"{found[api]['name']} {found[api]['version']}" for api in ("blas", "lapack"))
    built = f"numpy built with {blas}" + ("" if lapack == blas else f" (LAPACK {lapack})")
    runtime = ", ".join(
        f"{lib['internal_api']} {lib['version']} with {lib['architecture']} kernels on {lib['num_threads']} threads"
        f" ({lib['threading_layer']})"
        for lib in found["runtime"]
    )
    if not runtime:
        return f"{built}; kernels and threads not recorded ({found['runtime_unavailable']})"
    return f"{built}; running {runtime}"


def _simd(record: dict) -> str:
    simd = record.get("linear_algebra", {}).get("numpy_simd")
    if simd is None:
        return "not recorded"
    return f"baseline {', '.join(simd['baseline']) or 'none'}, dispatched {', '.join(simd['found']) or 'none'}"


def _software(record: dict) -> str:
    packages = ", ".join(f"{k} {v}" for k, v in record["packages"].items())
    differs = record.get("environment", {}).get("differs_from_lock", {})
    off = ", ".join(f"{name} {v['installed']} for {v['locked']}" for name, v in differs.items())
    locked = f"{len(differs)} package(s) off the lock: {off}" if differs else "the locked environment"
    return f"Python {record['machine']['python']}, {packages}; {locked}"


ENVIRONMENT_FACTS = (
    ("Commit", _commit),
    ("Machine", _machine),
    ("BLAS/LAPACK", _linear_algebra),
    ("numpy SIMD", _simd),
    ("Software", _software),
    ("Built-in estimators", lambda record: f"on the {record.get('backend', 'numpy')} path"),
)


def left_out(config_dir: Path, present: list[Experiment]) -> list[str]:
    """The configs in `config_dir` without a result set among `present`, by name (none when the folder holds no
    readable configs)."""
    try:
        configs = all_configs(config_dir)
    except ConfigError:
        return []
    names = {e.name for e in present}
    return [c.name for c in configs if c.name not in names]


def _left_out_line(ctx: ReportContext, config_dir: Path, present: list[Experiment]) -> str:
    """One line naming what the report leaves out for want of results: configs, and the benchmarks."""
    absent = [f"`{name}`" for name in left_out(config_dir, present)]
    if not (ctx.results_dir / BENCHMARKS).is_file():
        absent.append("the speed benchmarks (`make bench`)")
    if not absent:
        return ""
    return (
        f"_Left out, with no results in the results folder: {', '.join(absent)}. A config's results come from "
        "`rigidbench run experiments/configs/NAME.toml` (its data may be missing)._\n"
    )


REPORT_HEAD = [
    "# Replication report: Walker, Shao & Volz (1991)",
    "",
    "_Generated by `rigidbench report` from the files in the results folder; do not edit by hand._",
    "",
    'M. W. Walker, L. Shao, R. A. Volz, "Estimating 3-D location parameters using dual number quaternions", '
    "CVGIP: Image Understanding 54(3):358-367, 1991. Published values: `experiments/published/`.",
    "",
]


def render(
    ctx: ReportContext,
    experiments: list[Experiment],
    config_dir: Path | None = CONFIG_DIR,
    head: list[str] = REPORT_HEAD,
) -> str:
    """The report: `head`, then a section per experiment and the summaries (one line names the configs without
    results unless `config_dir` is None)."""
    sections = [feeder_section(ctx)]
    sections += [KINDS[e.kind].report_module().section(ctx, e) for e in experiments]
    sections += [_left_out_line(ctx, config_dir, experiments) if config_dir else ""]
    sections += [which_estimator_section(ctx, experiments)]
    sections += [benchmarks_section(ctx), environment_section(ctx, experiments)]
    return "\n".join(head) + "\n" + "\n".join(s for s in sections if s)


def write_report(
    results_dir: Path,
    paper_dir: Path,
    config_dir: Path | None = CONFIG_DIR,
    out: Path | None = None,
    head: list[str] = REPORT_HEAD,
) -> list[Path]:
    """Write the report (`out`, default paper_dir/report.md) and every figure beside it, as one set."""
    out = Path(out) if out is not None else Path(paper_dir) / REPORT
    ctx = ReportContext(results_dir, out.parent)
    experiments = experiments_in(results_dir)
    figures = [experiment.figure for experiment in experiments if experiment.figure]
    check_writable_folder(out.parent, [*figures, out.name], what=f"the report's folder (for {out.name})")
    files = {}
    for experiment in experiments:
        if experiment.figure:
            files[experiment.figure] = svg_text(KINDS[experiment.kind].report_module().figure(ctx, experiment))
    files[out.name] = render(ctx, experiments, config_dir, head)
    return publish(out.parent, files)
