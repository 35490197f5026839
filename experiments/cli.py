"""The `rigidbench` command line: each subcommand calls one library function and prints its outcome."""

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Sequence
from pathlib import Path

from rigidbench import estimators
from rigidbench.estimators import UnknownEstimatorError
from rigidbench.estimators.checks import run_checks
from rigidbench.estimators.registry import historical_names

from .distribution import extra_providing


def _list(args: argparse.Namespace) -> int:
    selected = historical_names() if args.historical else estimators.names()
    width = max([18, *(len(name) + 1 for name in selected)])
    for name in selected:
        estimator = estimators.get(name)
        features = "points + directions" if estimator.supports_directions else "points only"
        if estimator.historical:
            features = f"historical, deliberately defective; {features}"
        print(f"{name:<{width}} {estimator.summary}")
        print(f"{'':<{width}} [{features}; {estimator.origin}]")
        print(f"{'':<{width}} {estimator.reference}")
    if not args.historical:
        for name, reason in sorted(estimators.unavailable().items()):
            print(f"{name:<{width}} (not available: {reason})")
    return 0


def _known(names: Sequence[str]) -> None:
    for name in names:
        estimators.get(name)  # an unknown name: UnknownEstimatorError, naming the known ones and the closest


def _check(args: argparse.Namespace) -> int:
    _known(args.names)
    selected = args.names or estimators.names()
    failed, not_run = [], 0
    for name in selected:
        results = run_checks(estimators.get(name))
        for result in results:
            if not result.run:
                not_run += 1
                continue
            status = "PASS" if result.passed else "FAIL"
            scope = " [framework]" if result.framework else ""
            print(f"{status} {name} {result.check}{scope}" + (f": {result.detail}" if result.detail else ""))
            if not result.passed:
                failed.append(f"{name} {result.check}")
        skipped = [r for r in results if not r.run]
        if skipped:
            print(f"NOT RUN {name}: {len(skipped)} more check(s); {skipped[0].detail.removeprefix('not run: ')}")
    print(
        "\n[framework] marks checks of what rigidbench guarantees whatever an estimator answers (validation, the "
        "uniqueness checks, masks): a failure there is rigidbench's; the others judge the estimator's own answers"
    )
    if failed or not_run:
        print(f"\n{len(failed)} check(s) failed, {not_run} not run: " + ", ".join(failed), file=sys.stderr)
        return 1
    print(f"\nall checks passed for {', '.join(selected)}")
    return 0


def _align(args: argparse.Namespace) -> int:
    from .align import align

    # Only what was given: the library's defaults are the command's.
    given = {k: getattr(args, k) for k in ("estimator", "frontend", "init", "truth", "data_dir", "inlier_distance")}
    result = align(args.source, args.target, **{k: v for k, v in given.items() if v is not None})
    print(json.dumps(result.as_json()) if args.json else result.summary())
    return 0


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator:
    """In-process unless --workers or --scheduler asks for Dask (imported only then)."""
    if args.workers is None and args.scheduler is None:
        from .executors import InProcess

        yield InProcess()
        return
    from .executors import dask_executor

    with dask_executor(args.workers, args.scheduler) as executor:
        yield executor


def _cells_failed(error) -> int:
    """Exit 1 for failed cells; an estimator's own failure (its bug) is re-raised for main's traceback and exit 3."""
    print(f"rigidbench: {error}", file=sys.stderr)
    own = [e for e in error.failures.values() if isinstance(e, estimators.EstimatorError)]
    if own:
        raise own[0]
    return 1


def _print_counts(counts) -> None:
    print(f"cells: {counts.computed} computed, {counts.resumed} resumed")


def _run(args: argparse.Namespace) -> int:
    from . import config, runner
    from .datasets import MissingDataError

    overrides = {"estimators": args.estimators} if args.estimators else None
    experiment = config.load(args.config, overrides=overrides)
    counts = runner.CellCounts()
    try:
        with _executor(args) as executor:
            written = runner.run(experiment, args.out, args.data_dir, executor, args.resume, counts)
    except MissingDataError as error:  # absent data is a lab's situation, not a failure: say so and go on
        _warn_skipped(f"{experiment.name}: {error}")
        return 0
    except runner.CellsFailedError as error:
        return _cells_failed(error)
    for path in written:
        print(f"wrote {path}")
    _print_counts(counts)
    return 0


def _names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _reproduce(args: argparse.Namespace) -> int:
    from . import config, runner

    experiments = None
    if args.estimators:
        overrides = {"estimators": args.estimators}
        experiments = [config.load(path, overrides=overrides) for path in config.config_paths(config.CONFIG_DIR)]
    counts = runner.CellCounts()
    try:
        with _executor(args) as executor:
            written, skipped = runner.reproduce(
                args.out,
                args.paper,
                data_dir=args.data_dir,
                experiments=experiments,
                executor=executor,
                resume=args.resume,
                counts=counts,
            )
    except runner.CellsFailedError as error:
        return _cells_failed(error)
    for path in written:
        print(f"wrote {path}")
    _print_counts(counts)
    for message in skipped:
        _warn_skipped(message)
    return 0


def _warn_skipped(message: str) -> None:
    """One line on stderr per experiment whose data is absent (`message` names it and what is missing)."""
    print(f"rigidbench: warning: skipped {message}", file=sys.stderr)


def _diff(args: argparse.Namespace) -> int:
    from . import config, diff

    try:
        experiments = (
            diff.recorded_experiments(args.expected)
            if args.configs_from_results
            else diff.load_configs(args.configs or [config.CONFIG_DIR])
        )
        result = diff.compare_results(args.expected, args.actual, experiments, args.only, args.strict, args.data_dir)
    except (diff.UncomparableError, config.ConfigError) as error:
        print(f"rigidbench diff: {error}", file=sys.stderr)
        return 2
    provenances = result.provenances
    for note in provenances.warnings + provenances.dirty:
        print(f"warning: {note}", file=sys.stderr)
    if args.strict and provenances.dirty:
        print(
            "rigidbench diff --strict: a result set made from uncommitted changes proves nothing about the code "
            "committed; commit, then regenerate it",
            file=sys.stderr,
        )
        return 2
    details = diff.detail_lines(result, None if args.details else args.limit)
    summary = diff.summary_lines(result, None if args.details else diff.SUMMARY_WORST)
    print("\n".join(summary + (["", *details] if details else [])))
    failures = result.failures
    if failures:
        print(f"\n{len(failures)} cell(s) drifted beyond tolerance", file=sys.stderr)
        return 1
    loose = len(result.drifts)
    print(f"results agree ({loose} loose timing difference(s) noted)" if loose else "results agree")
    return 0


def _limit(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"the number of drifting cells to list is a whole number, not {text!r}")
    return int(text)


def _evaluate(args: argparse.Namespace) -> int:
    from .evaluate import AGAINST, CONFIGS, evaluate

    _known([args.name])
    against, configs = tuple(args.against or AGAINST), tuple(args.experiments or CONFIGS)
    result = evaluate(args.name, args.out, against, configs, data_dir=args.data_dir)
    for path in result.files:
        print(f"wrote {path}")
    failing = [r.check for r in result.checks if not r.passed]
    print(
        f"{args.name}: {len(result.checks) - len(failing)} of {len(result.checks)} checks pass; report card "
        f"{args.out / 'paper' / 'report.md'}"
    )
    return 1 if failing else 0


def _traj_ape(args: argparse.Namespace) -> int:
    from .trajectories.files import ape_of_files

    result = ape_of_files(
        args.reference,
        args.estimate,
        args.format,
        args.align,
        args.estimator,
        args.relation,
        args.times,
        args.max_diff,
        args.offset,
    )
    print(json.dumps(result.as_json()) if args.json else result.summary())
    return 0


def _traj_rpe(args: argparse.Namespace) -> int:
    from .trajectories.files import rpe_of_files

    result = rpe_of_files(
        args.reference,
        args.estimate,
        args.format,
        args.delta,
        args.unit,
        args.align,
        args.estimator,
        args.relation,
        args.all_pairs,
        args.pairs_from_reference,
        args.times,
        args.max_diff,
        args.offset,
    )
    print(json.dumps(result.as_json()) if args.json else result.summary())
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    for path in write_report(args.results, args.out.parent, args.configs, out=args.out):
        print(f"wrote {path}")
    return 0


def _bench_report(args: argparse.Namespace) -> int:
    from . import benchmarks

    for path in benchmarks.write_report(args.json, args.out, args.summary):
        print(f"wrote {path}")
    return 0


def _bench_compare(args: argparse.Namespace) -> int:
    from . import benchmarks

    band = benchmarks.NOISE_BAND if args.band is None else args.band
    lines, regressions = benchmarks.compare(args.baseline, args.current, band)
    print("\n".join(lines))
    if regressions:
        print(
            f"\n{len(regressions)} benchmark(s) slower than the baseline by more than {band:.0%}, "
            "relative to the cross-covariance matmul of their own run",
            file=sys.stderr,
        )
        return 1
    print(f"\nno regression beyond the {band:.0%} noise band")
    return 0


DEFAULT_OUT = Path("rigidbench-results")
"""Where run and reproduce write unless told: never into the committed results/ by default."""

DIFF_LIMIT = 20
"""How many drifting cells `diff` lists after its summary unless told: a regression drifts thousands."""

DATA_HELP = "folder with the real scans (default: $RIGIDBENCH_DATA, else ../shared/data beside the project)"


def _workers(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"the number of workers is a whole number of at least 1, not {text!r}")
    return int(text)


def _cell_options(command: argparse.ArgumentParser) -> None:
    where = command.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help="run the cells on a local Dask cluster of N worker processes (needs the distributed extra; default: "
        "none, the cells run one after another in this process)",
    )
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the cells on the running Dask cluster whose scheduler is at ADDRESS, as tcp://host:port (needs "
        "the distributed extra; default: none, the cells run in this process)",
    )
    command.add_argument(
        "--resume",
        action="store_true",
        help="reuse the cells an interrupted run of the same config and code finished into --out, and skip an "
        "experiment already published there by this code (default: off, every cell is computed afresh)",
    )


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="rigidbench", description="Benchmark closed-form 3-D rigid transform estimators and reproduce the paper."
    )
    commands = top.add_subparsers(
        dest="command",
        required=True,
        metavar="COMMAND",
        help="what to do; `rigidbench COMMAND -h` explains its options",
    )
    listing = commands.add_parser("list", help="list the registered estimators")
    listing.add_argument(
        "--historical",
        action="store_true",
        help="list the historical variants instead: deliberately defective SVDs, candidates for Table 3's SVD column",
    )
    listing.set_defaults(run=_list)
    check = commands.add_parser("check", help="run the conformance kit on estimators (default: all)")
    check.add_argument(
        "names",
        nargs="*",
        metavar="NAME",
        help="an estimator to check, by its registered name as `rigidbench list` shows it (default: every "
        "registered estimator)",
    )
    check.set_defaults(run=_check)
    align = commands.add_parser("align", help="register two scans; with --truth, the pose errors")
    align.add_argument("source", type=Path, metavar="SOURCE", help="the scan to move (.ply, .pcd, .npy, KITTI .bin)")
    align.add_argument("target", type=Path, metavar="TARGET", help="the scan it is registered to")
    align.add_argument("--estimator", metavar="NAME", help="a registered estimator (default: dq)")
    align.add_argument(
        "--frontend",
        help="kdtree (default), kdtree+normals, open3d, open3d+global (global registration first) or kiss-icp",
    )
    align.add_argument(
        "--init",
        help="start pose: a 4x4 text file or 'identity' (default: the identity; for open3d+global, its global "
        "registration)",
    )
    align.add_argument(
        "--truth",
        help="ground truth T_target_source: a 4x4 text file, or DATASET:TARGET:SOURCE (bunny:bun000:bun045), "
        "small_gicp or 3dmatch",
    )
    align.add_argument(
        "--inlier-distance",
        type=float,
        metavar="DISTANCE",
        help="what fitness counts (default: 2 x the target's point spacing)",
    )
    align.add_argument("--data-dir", type=Path, help=DATA_HELP)
    align.add_argument("--json", action="store_true", help="one JSON object instead of the text")
    align.set_defaults(run=_align)

    from .paths import CONFIG_DIR, PAPER_DIR, RESULTS_DIR

    out_help = f"results folder (default: ./{DEFAULT_OUT}; the committed results/ only when named)"
    estimators_help = (
        "comma-separated registered estimators to run instead of the config's list, a plugin beside built-ins say "
        "(default: the config's own list)"
    )
    run = commands.add_parser("run", help="run one experiment config")
    run.add_argument(
        "config", type=Path, help="the experiment's config, a TOML file (the paper's are in experiments/configs/)"
    )
    run.add_argument("--out", type=Path, default=DEFAULT_OUT, help=out_help)
    run.add_argument("--estimators", type=_names, default=None, metavar="NAMES", help=estimators_help)
    run.add_argument("--data-dir", type=Path, default=None, help=DATA_HELP)
    _cell_options(run)
    run.set_defaults(run=_run)
    reproduce = commands.add_parser("reproduce", help="run every config, then write the report and its figures")
    reproduce.add_argument("--out", type=Path, default=DEFAULT_OUT, help=out_help)
    reproduce.add_argument(
        "--paper",
        type=Path,
        default=None,
        help="folder for the report and its figures (default: the committed paper/ when --out is results/, else "
        "a paper folder inside --out)",
    )
    reproduce.add_argument("--estimators", type=_names, default=None, metavar="NAMES", help=estimators_help)
    reproduce.add_argument("--data-dir", type=Path, default=None, help=DATA_HELP)
    _cell_options(reproduce)
    reproduce.set_defaults(run=_reproduce)
    diff = commands.add_parser(
        "diff",
        help="compare two results folders within the configs' tolerances",
        description="Compare the experiments both folders hold, cell by cell within each config's tolerances: a "
        "summary per experiment (cells compared and drifted, the worst relative drift per estimator and per column), "
        "then the worst drifting cells. Exit 0 when every cell compared agrees (loose timing columns never fail), "
        "1 when one drifts, 2 when the folders cannot be compared.",
    )
    diff.add_argument(
        "expected",
        type=Path,
        metavar="EXPECTED",
        help="the results folder to compare against, the reference (CI: the committed results/)",
    )
    diff.add_argument(
        "actual", type=Path, metavar="ACTUAL", help="the results folder to check (CI: a fresh regeneration)"
    )
    diff.add_argument(
        "--configs",
        type=Path,
        nargs="+",
        action="extend",
        default=None,
        metavar="PATH",
        help="config folders or *.toml files declaring the tables and tolerances, one or several, after EXPECTED "
        "and ACTUAL (default: experiments/configs/)",
    )
    diff.add_argument(
        "--configs-from-results",
        action="store_true",
        help="compare the experiments whose configs EXPECTED's provenance records, instead of --configs",
    )
    diff.add_argument(
        "--only",
        type=_names,
        default=(),
        metavar="NAMES",
        help="compare only these experiments (comma-separated config names, e.g. table3,fig4)",
    )
    diff.add_argument(
        "--limit",
        type=_limit,
        default=DIFF_LIMIT,
        metavar="N",
        help="list at most the N worst drifting cells after the summary (default: %(default)s; 0: summary only)",
    )
    diff.add_argument(
        "--details",
        action="store_true",
        help="list every drifting cell and every loose (timing) difference, not only the worst --limit, and "
        "name every drifting column and estimator in the summary",
    )
    diff.add_argument(
        "--strict",
        action="store_true",
        help="exit 2 when either side was made from uncommitted changes to files its run read, or when ACTUAL "
        "lacks an experiment EXPECTED holds whose data are present (CI uses this)",
    )
    diff.add_argument(
        "--data-dir",
        type=Path,
        default=None,
        help=DATA_HELP + "; an experiment whose data are absent there may be missing from ACTUAL even with --strict",
    )
    diff.set_defaults(run=_diff)
    from .evaluate import AGAINST, CONFIGS

    evaluate = commands.add_parser(
        "evaluate",
        help="an estimator through the kit and the experiments, with a card",
        description="Run the conformance kit on NAME, then the experiments with NAME beside the comparison "
        "estimators, into --out (the committed results are read, never written), and write a report card into "
        "OUT/paper/report.md.",
    )
    evaluate.add_argument("name", metavar="NAME", help="a registered estimator (a plugin, say)")
    evaluate.add_argument(
        "--against",
        type=_names,
        default=None,
        metavar="NAMES",
        help=f"comma-separated estimators to run beside NAME and check against the committed results "
        f"(default: {','.join(AGAINST)})",
    )
    evaluate.add_argument(
        "--experiments",
        type=_names,
        default=None,
        metavar="CONFIGS",
        help=f"comma-separated config names in experiments/configs/ (default: {','.join(CONFIGS)}: every "
        "accuracy study that needs no data files and no timing)",
    )
    evaluate.add_argument(
        "--out",
        type=Path,
        default=Path("rigidbench-evaluation"),
        help="folder for the fresh result sets and the card (default: ./%(default)s)",
    )
    evaluate.add_argument("--data-dir", type=Path, default=None, help=DATA_HELP)
    evaluate.set_defaults(run=_evaluate)
    report = commands.add_parser(
        "report",
        help="write the report and its figures from a results folder (no runs)",
        description="Write the report and its figures from the result sets a results folder holds (no experiment "
        "runs); one line names the configs in --configs that have no results there.",
    )
    report.add_argument(
        "--results",
        type=Path,
        default=RESULTS_DIR,
        help="folder of result sets, as `rigidbench run --out` writes them (default: %(default)s)",
    )
    report.add_argument(
        "--out",
        type=Path,
        default=PAPER_DIR / "report.md",
        help="the report file; its figures go beside it (default: %(default)s)",
    )
    report.add_argument(
        "--configs",
        type=Path,
        default=CONFIG_DIR,
        help="folder of configs whose missing results the report names (default: %(default)s)",
    )
    report.set_defaults(run=_report)

    bench_report = commands.add_parser("bench-report", help="write results/benchmarks.md from pytest-benchmark JSON")
    bench_report.add_argument(
        "json",
        type=Path,
        help="the JSON file of a pytest-benchmark run (pytest --benchmark-json FILE; `make bench` writes "
        ".benchmarks/latest.json)",
    )
    bench_report.add_argument(
        "--out",
        type=Path,
        default=RESULTS_DIR / "benchmarks.md",
        help="the report to write (default: results/benchmarks.md)",
    )
    bench_report.add_argument(
        "--summary",
        type=Path,
        default=None,
        help="also write the run's JSON without its raw round times to this file, small enough to commit as a "
        "baseline for bench-compare (default: not written)",
    )
    bench_report.set_defaults(run=_bench_report)
    compare = commands.add_parser("bench-compare", help="flag benchmarks that regressed against a baseline run")
    compare.add_argument(
        "baseline",
        type=Path,
        help="the benchmark JSON to compare against: a pytest-benchmark file or a bench-report --summary "
        "(`make bench-compare` uses the committed results/benchmarks.json)",
    )
    compare.add_argument("current", type=Path, help="the benchmark JSON of the run to judge, in either form")
    compare.add_argument(
        "--band",
        type=float,
        default=None,
        help="how much slower a benchmark may get before it counts as a regression, as a fraction of its baseline "
        "time, both relative to the cross-covariance matmul of their own run (default: 0.3, that is 30%%)",
    )
    compare.set_defaults(run=_bench_compare)
    _traj_commands(commands)
    return top


def _traj_kitti(args: argparse.Namespace) -> int:
    from .trajectories.files import kitti_of_files

    result = kitti_of_files(args.reference, args.estimate, args.format, args.compat, args.times)
    print(json.dumps(result.as_json()) if args.json else result.summary())
    return 0


def _traj_options(command: argparse.ArgumentParser) -> None:
    """What `traj ape` and `traj rpe` share: the files, their format and pairing, the alignment and the relation."""
    from .trajectories.alignment import DEFAULT_ESTIMATOR, MODES
    from .trajectories.associate import MAX_DIFF
    from .trajectories.files import RELATION_NAMES

    command.add_argument("reference", type=Path, metavar="REF", help="the reference (ground-truth) trajectory file")
    command.add_argument("estimate", type=Path, metavar="EST", help="the estimated trajectory file")
    command.add_argument(
        "--format",
        required=True,
        choices=("kitti", "tum"),
        help="kitti: 12 numbers a line, the row-major 3x4 pose; tum: 't x y z qx qy qz qw' a line",
    )
    command.add_argument(
        "--align",
        choices=MODES,
        default="none",
        help="none (default), se3 (rotation and translation fitted to the positions), sim3 (also a scale), "
        "scale (the scale alone) or origin (the first poses made equal), as evo's alignment options",
    )
    command.add_argument(
        "--estimator",
        metavar="NAME",
        default=DEFAULT_ESTIMATOR,
        help=f"the registered estimator that fits se3, sim3 and scale (default: {DEFAULT_ESTIMATOR}); the scale "
        "is Umeyama's on its rotation",
    )
    command.add_argument(
        "--relation",
        choices=tuple(RELATION_NAMES),
        default="trans_part",
        help="what of each error pose is measured, by evo's names: trans_part (default; trans for short), "
        "rot_part, angle_deg, angle_rad, full or point_distance",
    )
    command.add_argument(
        "--times",
        type=Path,
        metavar="FILE",
        help="a KITTI times file (one time a line) timing the frames of both files (default: none, the frames "
        "pair by number)",
    )
    command.add_argument(
        "--max-diff",
        type=float,
        default=MAX_DIFF,
        metavar="SECONDS",
        help=f"timestamps further apart are no match (default: {MAX_DIFF}, as evo's)",
    )
    command.add_argument(
        "--offset",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="added to the estimate's timestamps before matching (default: 0)",
    )
    command.add_argument("--json", action="store_true", help="one JSON object, evo's statistics under evo's names")


def _traj_commands(commands) -> None:
    traj = commands.add_parser("traj", help="trajectory metrics as evo computes them, any estimator aligning")
    metrics = traj.add_subparsers(
        dest="metric", required=True, metavar="METRIC", help="the metric; `rigidbench traj METRIC -h` explains it"
    )
    ape = metrics.add_parser("ape", help="the absolute pose error of an estimate against its reference")
    _traj_options(ape)
    ape.set_defaults(run=_traj_ape)
    rpe = metrics.add_parser("rpe", help="the relative pose error over pairs of poses a delta apart")
    _traj_options(rpe)
    rpe.add_argument("--delta", type=float, required=True, help="how far apart the poses of a pair are, in --unit")
    rpe.add_argument(
        "--unit",
        choices=("frames", "m"),
        default="frames",
        help="frames (default) or m, the path length travelled between the poses of a pair",
    )
    rpe.add_argument(
        "--all-pairs",
        action="store_true",
        help="every pair a delta apart, overlapping, instead of consecutive ones (default: consecutive)",
    )
    rpe.add_argument(
        "--pairs-from-reference",
        action="store_true",
        help="choose the pairs on the reference's path instead of the estimate's (evo's default: the estimate's)",
    )
    rpe.set_defaults(run=_traj_rpe)
    kitti = metrics.add_parser("kitti", help="the KITTI odometry drift over 100-800 m segments, as the devkit's")
    kitti.add_argument("reference", type=Path, metavar="REF", help="the ground-truth trajectory file")
    kitti.add_argument("estimate", type=Path, metavar="EST", help="the estimated trajectory file, one pose per frame")
    kitti.add_argument(
        "--format",
        choices=("kitti", "tum"),
        default="kitti",
        help="kitti (default): the row-major 3x4 pose a line; tum: timestamped, associated as `traj ape` does",
    )
    kitti.add_argument(
        "--compat",
        choices=("devkit", "kiss-icp"),
        default="devkit",
        help="devkit (default): the devkit's definition, degrees by 180/pi; kiss-icp: kiss_icp.metrics.sequence_error, "
        "which converts by 180/3.14",
    )
    kitti.add_argument("--times", type=Path, metavar="FILE", help="a KITTI times file timing the frames of both files")
    kitti.add_argument("--json", action="store_true", help="translation_percent and rotation_deg_per_m as JSON")
    kitti.set_defaults(run=_traj_kitti)


_USER_ERRORS = {
    "align": ("AlignError",),
    "config": ("ConfigError",),
    "atomic": ("OutputFolderError",),
    "diff": ("UncomparableError",),
    "executors": ("SchedulerUnreachableError",),
    "datasets": ("MissingDataError", "DatasetError"),
    "scans": ("ScanFormatError",),
    "benchmarks": ("BenchmarkFileError",),
    "trajectories.errors": ("TrajectoryError",),
}


def user_errors() -> tuple[type[BaseException], ...]:
    """What a user acts on (a name, a config, a folder, an address, data): a message and exit 2. Anything else is
    a bug in the code and keeps its traceback (exit 1). Only a module already imported can have raised its error,
    so none is imported here: the core install, without pandas, reaches this too."""
    loaded = {module: sys.modules.get(f"{__package__}.{module}") for module in _USER_ERRORS}
    own = tuple(getattr(loaded[m], name) for m, names in _USER_ERRORS.items() if loaded[m] for name in names)
    return (UnknownEstimatorError, estimators.InvalidInputError, estimators.DegenerateInputError, *own)


def _terminate(number: int, _frame) -> None:
    # SIGTERM as an exception, so that a killed run cleans up its temporary files as an interrupted one does.
    raise SystemExit(128 + number)


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main_thread else None
    try:
        status = args.run(args)
        sys.stdout.flush()  # here, not at exit, so that a reader that stopped early is met below
        return status
    except BrokenPipeError:  # the reader stopped early (`rigidbench list | head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except ModuleNotFoundError as error:
        extra = extra_providing((error.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            f"rigidbench {args.command} needs the {extra!r} extra ({error}): pip install 'rigidbench[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except estimators.EstimatorError as error:  # an estimator's own failure: its bug, with the traceback to fix it
        traceback.print_exception(error, file=sys.stderr)
        print(f"rigidbench: {error}", file=sys.stderr)
        return 3
    except Exception as error:
        if not isinstance(error, user_errors()):
            raise
        print(f"rigidbench: {error.args[0] if isinstance(error, KeyError) else error}", file=sys.stderr)
        return 2
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
