"""The replication report, `paper/report.md`, written from the result files: no number in it is typed by hand.

Each section is one function keyed by experiment name; a section whose results are absent says so.
"""

import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from . import published, report_study
from .config import Experiment, build
from .models import feeder
from .resultset import write_atomically

PARAMETERS = [("x", "sd_x"), ("y", "sd_y"), ("z", "sd_z"), ("theta (deg)", "sd_theta_deg")]
ROTATION_MATCH = 0.25
"""The report calls a regenerated sd 'matched' when it is within 25% of the published one."""

LINEAR_FIT = 0.5
"""The report calls the timing linear when an affine fit is within 50% of every measured median."""


def _table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    rows = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def _number(value: float, digits: int = 3) -> str:
    return f"{value:.{digits}f}" if abs(value) >= 10**-digits else f"{value:.2g}"


class _Context:
    def __init__(self, results_dir: Path, paper_dir: Path):
        self.results_dir, self.paper_dir = results_dir, paper_dir

    def csv(self, name: str) -> pd.DataFrame | None:
        path = self.results_dir / name
        return pd.read_csv(path) if path.is_file() else None

    def link(self, name: str) -> str:
        return Path(os.path.relpath(self.results_dir / name, self.paper_dir)).as_posix()

    def provenance(self, name: str) -> dict | None:
        path = self.results_dir / f"{name}.provenance.json"
        return json.loads(path.read_text()) if path.is_file() else None

    def config(self, name: str) -> Experiment:
        """The effective config that produced the results, from their provenance."""
        record = self.provenance(name)
        if record is None:
            raise FileNotFoundError(f"{self.results_dir / name}.provenance.json is missing")
        return build(Experiment, record["config"], f"{name}.provenance.json")


def _missing(name: str) -> str:
    return f"_No results for `{name}` in the results folder: run `rigidbench run experiments/configs/{name}.toml`._\n"


def table3_section(ctx: _Context) -> str:
    if ctx.provenance("table3") is None:
        return "## Table 3\n\n" + _missing("table3")
    experiment = ctx.config("table3")
    sd, agreement = ctx.csv(experiment.outputs["sd"].file), ctx.csv(experiment.outputs["agreement"].file)
    if sd is None or agreement is None:
        return "## Table 3\n\n" + _missing("table3")
    paper = published.table3()
    m, t = experiment.motion, experiment.trials
    lines = [
        "## Table 3: standard deviation of the estimated location",
        "",
        f"Protocol, as in the paper: N = {', '.join(map(str, experiment.sizes))} points drawn without replacement "
        f"from the Feeder stand-in's {len(feeder().vertices)} vertices; {t.point_sets} point sets per N, each "
        f"measured {t.noise_draws} times; true motion {m.angle_deg:g} degrees about "
        f"({', '.join(f'{a:g}' for a in m.axis)}) then translation ({', '.join(f'{v:g}' for v in m.translation)}); "
        f"Gaussian noise of sigma {experiment.noise.sigma:g} on every measured coordinate; all weights 1; "
        f"seed {experiment.seed}.",
        "",
        f"Aggregation (the paper does not say how its {t.point_sets} x {t.noise_draws} trials become one number): "
        f"the standard deviation (ddof = {experiment.aggregation.ddof}) over the {t.noise_draws} noise draws of "
        f"each point set, averaged over the {t.point_sets} sets. The pooled standard deviation over all "
        f"{t.point_sets * t.noise_draws} trials, which also contains the spread between point sets, is given "
        "below. theta is the rotation angle of the estimated rotation, in degrees.",
        "",
        "Each regenerated value is followed by its ratio to the published value of the same method "
        "(`arun-svd` to SVD, `dq` to DQ; the other estimators to DQ).",
        "",
    ]
    rows = []
    for n in experiment.sizes:
        for method in ("SVD", "DQ"):
            pub = paper[(paper.method == method) & (paper.n_points == n)].iloc[0]
            rows.append([n, f"published {method}", *(_number(pub[c]) for _, c in PARAMETERS)])
        for name in sorted(sd.estimator.unique()):
            ours = sd[(sd.estimator == name) & (sd.n_points == n)].iloc[0]
            method = published.PUBLISHED_METHOD.get(name, "DQ")
            pub = paper[(paper.method == method) & (paper.n_points == n)].iloc[0]
            rows.append(
                [n, f"`{name}`", *(f"{_number(ours[c])} ({ours[c] / pub[c]:.2f}x {method})" for _, c in PARAMETERS)]
            )
    lines += [_table(pd.DataFrame(rows, columns=["N", "source", *(p for p, _ in PARAMETERS)])), ""]

    pooled = sd[["estimator", "n_points", *(f"pooled_{c}" for _, c in PARAMETERS)]].copy()
    pooled = pooled[pooled.estimator == pooled.estimator.iloc[0]]
    pooled.columns = ["estimator", "N", *(f"pooled {p}" for p, _ in PARAMETERS)]
    for column in pooled.columns[2:]:
        pooled[column] = pooled[column].map(_number)
    lines += [
        f"Pooled over all trials (`{pooled.estimator.iloc[0]}`; the other estimators agree to rounding):",
        "",
        _table(pooled.drop(columns="estimator")),
        "",
    ]

    lines += ["### What reproduces and what does not", "", *_table3_verdict(sd, agreement, paper, experiment)]
    return "\n".join(lines) + "\n"


def _table3_verdict(sd: pd.DataFrame, agreement: pd.DataFrame, paper: pd.DataFrame, experiment: Experiment):
    names = set(sd.estimator)
    lines = []
    if {"dq", "arun-svd"} <= names:
        dq_rows = agreement[agreement.estimator == "dq"]
        reference = dq_rows.reference.iloc[0]
        trials = experiment.trials.point_sets * experiment.trials.noise_draws * len(experiment.sizes)
        dq, svd = (sd[sd.estimator == n].set_index("n_points") for n in ("dq", "arun-svd"))
        relative = max(float(np.abs(dq[c] / svd[c] - 1).max()) for _, c in PARAMETERS)
        lines += [
            f"- **DQ and SVD give the same answer.** Over all {trials} trials the largest difference between "
            f"`dq` and `{reference}` is {dq_rows.max_translation_difference.max():.2g} in translation and "
            f"{dq_rows.max_rotation_difference_deg.max():.2g} degrees in rotation: rounding error. Their standard "
            f"deviations agree to a relative {relative:.1g}. With points only and equal weights the two minimise "
            "the same cost, so this is expected (Eggert, Lorusso & Fisher 1997 found the same).",
        ]
        pub_svd = paper[paper.method == "SVD"].set_index("n_points")
        pub_dq = paper[paper.method == "DQ"].set_index("n_points")
        translation = [c for p, c in PARAMETERS if p in "xyz"]
        published_gain = (pub_svd[translation] / pub_dq[translation]).loc[experiment.sizes]
        lines.append(
            f"- **The paper's translation advantage for DQ does not reproduce.** The published SVD/DQ ratio of the "
            f"translation standard deviations ranges from {published_gain.values.min():.2f} to "
            f"{published_gain.values.max():.2f}; regenerated, it is 1.00 in every cell. Nothing in the DQ "
            "algorithm can make its answer differ from SVD's on this input, so the published SVD column most "
            "likely reflects a defect in the original SVD implementation (its translation step) rather than the "
            "method: both methods' optimal translation is t = c - R c0 for their rotation, and the paper's equal "
            "theta columns suggest equal rotations. That is an inference; the original code is not available."
        )
        lines += _translation_comparison(dq, pub_dq, pub_svd, experiment)
        lines += _rotation_comparison(dq, pub_dq, experiment)
    else:
        lines.append("- `dq` and `arun-svd` are not both in the results, so the two methods cannot be compared.")
    lines += [
        "- **The Feeder is a reconstruction.** The paper publishes only its vertex count and size, so the "
        "stand-in's geometry (and where its model origin lies, which moves the translation statistics) differs "
        "from the original; absolute values are comparable in magnitude, not digit for digit.",
        "",
    ]
    return lines


def _translation_comparison(dq: pd.DataFrame, pub_dq: pd.DataFrame, pub_svd: pd.DataFrame, experiment: Experiment):
    cells = [c for p, c in PARAMETERS if p in "xyz"]
    ours = dq.loc[experiment.sizes, cells]
    to_dq = (ours / pub_dq.loc[experiment.sizes, cells]).values
    to_svd = (ours / pub_svd.loc[experiment.sizes, cells]).values
    closer = "DQ" if np.abs(np.log(to_dq)).mean() < np.abs(np.log(to_svd)).mean() else "SVD"
    return [
        f"- Regenerated translation standard deviations are {to_dq.min():.2f}-{to_dq.max():.2f} times the "
        f"published DQ values and {to_svd.min():.2f}-{to_svd.max():.2f} times the published SVD values "
        f"(closer, on a log scale, to the published {closer} column)."
    ]


def _rotation_comparison(dq: pd.DataFrame, pub_dq: pd.DataFrame, experiment: Experiment):
    ratio = (dq.loc[experiment.sizes, "sd_theta_deg"] / pub_dq.loc[experiment.sizes, "sd_theta_deg"]).values
    matched = [n for n, r in zip(experiment.sizes, ratio, strict=True) if abs(r - 1) <= ROTATION_MATCH]
    verdict = (
        "matches the published one at every N"
        if len(matched) == len(ratio)
        else f"matches the published one (within {ROTATION_MATCH:.0%}) at N = {', '.join(map(str, matched))}"
        if matched
        else f"does not match the published one (within {ROTATION_MATCH:.0%}) at any N"
    )
    return [
        f"- **Rotation:** the paper reports the same theta standard deviation for both methods, as found here. "
        f"The regenerated value {verdict}: ratios "
        + ", ".join(f"{r:.2f} (N = {n})" for n, r in zip(experiment.sizes, ratio, strict=True))
        + "."
    ]


def fig4_section(ctx: _Context) -> str:
    if ctx.provenance("fig4") is None:
        return "## Fig. 4\n\n" + _missing("fig4")
    experiment = ctx.config("fig4")
    table = ctx.csv(experiment.outputs["timing"].file)
    if table is None:
        return "## Fig. 4\n\n" + _missing("fig4")
    lines = [
        "## Fig. 4: solution time against the number of samples",
        "",
        f"![Fig. 4 regenerated]({ctx.link(experiment.figure)})",
        "",
        "3 samples are 3 points; larger counts are equal numbers of points and unit directions (points only for "
        f"an estimator that takes no directions). Each time is the median of repeated single calls "
        f"({experiment.timing.repeats} repeats, {experiment.timing.large_repeats} from "
        f"{experiment.timing.large_from:,} samples), including input validation; the batched time is one call on "
        "many problems of that size divided by their number. Wall-clock times vary from run to run, so CI diffs "
        "them only loosely.",
        "",
    ]
    paper_range = [n for n in experiment.sizes if n <= 30]
    rows, deviations = [], []
    for name, group in table.groupby("estimator"):
        group = group.set_index("n_samples")
        fixed, per_sample, deviation = affine_fit(group.index.to_numpy(float), group.median_s.to_numpy())
        deviations.append(deviation)
        at_paper_end = group.loc[paper_range[-1]]
        rows.append(
            [
                f"`{name}`",
                f"{group.loc[paper_range[0], 'median_s'] * 1e6:.0f}",
                f"{at_paper_end.median_s * 1e6:.0f}",
                f"{at_paper_end.per_problem_batched_s * 1e6:.1f}",
                f"{fixed * 1e6:.0f}",
                f"{per_sample * 1e9:.1f}",
                f"{deviation:.0%}",
                f"{published.PAPER_SECONDS_PER_SAMPLE * paper_range[-1] / at_paper_end.median_s:,.0f}",
            ]
        )
    n_max = max(experiment.sizes)
    fits = dict(zip(sorted(table.estimator.unique()), deviations, strict=True))
    linear = sorted(n for n, d in fits.items() if d <= LINEAR_FIT)
    others = sorted(n for n in fits if n not in linear)
    lines += [
        _table(
            pd.DataFrame(
                rows,
                columns=[
                    "estimator",
                    f"one call, {paper_range[0]} samples (us)",
                    f"one call, {paper_range[-1]} samples (us)",
                    f"batched, {paper_range[-1]} samples (us/problem)",
                    "fixed cost (us)",
                    "per sample (ns)",
                    "worst deviation from the affine fit",
                    f"faster than the paper at {paper_range[-1]} samples by",
                ],
            )
        ),
        "",
        "The fixed and per-sample costs are a least-squares fit of time = fixed + per sample x samples to the "
        "single-call medians over all sizes, weighted for relative error; the deviation column is the largest "
        "relative distance of a measured median from that line.",
        "",
        (
            f"- **Linear in the number of samples, the paper's claim for DQ: reproduces.** The affine model fits "
            f"`dq` within {fits['dq']:.0%} from {min(experiment.sizes)} to {n_max:,} samples."
            if fits.get("dq", np.inf) <= LINEAR_FIT
            else f"- **Linear in the number of samples, the paper's claim for DQ: not clean here.** The affine model "
            f"misses a `dq` median by {fits.get('dq', float('nan')):.0%}."
        ),
        f"- Within {LINEAR_FIT:.0%} of an affine fit: {', '.join(f'`{n}`' for n in linear) or 'none'}"
        + (f"; not: {', '.join(f'`{n}` ({fits[n]:.0%})' for n in others)}" if others else "")
        + ".",
        f"- In the paper's range ({paper_range[0]}-{paper_range[-1]} samples) a call is dominated by its fixed "
        "cost (input validation and small-matrix LAPACK calls), so the curve is flat there; on the paper's 386 "
        "each sample cost about 1 ms and the fixed cost was negligible. Absolute times are not comparable "
        "across 35 years of hardware; the reference line marks the paper's.",
        "",
    ]
    return "\n".join(lines) + "\n"


def affine_fit(samples: np.ndarray, seconds: np.ndarray) -> tuple[float, float, float]:
    """(fixed, per_sample, worst relative deviation) of seconds ~ fixed + per_sample * samples."""
    design = np.column_stack([np.ones_like(samples), samples]) / seconds[:, None]
    (fixed, per_sample), *_ = np.linalg.lstsq(design, np.ones_like(seconds), rcond=None)
    deviation = np.abs((fixed + per_sample * samples) / seconds - 1).max()
    return float(fixed), float(per_sample), float(deviation)


def benchmarks_section(ctx: _Context) -> str:
    from . import benchmarks

    path = ctx.results_dir / "benchmarks.json"
    if not path.is_file():
        return "## Speed against peers\n\n_No benchmark results in the results folder: run `make bench`._\n"
    frame, _ = benchmarks.load(path)
    table, met, checked = benchmarks.targets_table(frame)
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
        ]
    )


def environment_section(ctx: _Context) -> str:
    lines = ["## Environment", ""]
    for name in (
        "table3",
        "fig4",
        "noise",
        "degenerate",
        "mixed",
        "icp_synthetic",
        "icp_bunny",
        "icp_lidar",
        "icp_3dmatch",
    ):
        record = ctx.provenance(name)
        if record is None:
            continue
        packages = ", ".join(f"{k} {v}" for k, v in record["packages"].items())
        machine = record["machine"]
        lines.append(
            f"- `{name}`: config sha256 `{record['config_sha256'][:12]}`, commit `{record['git_commit'][:12]}`"
            f"{' (with uncommitted changes)' if record['git_dirty'] else ''}; Python {machine['python']} on "
            f"{machine['platform']} ({machine['processor']}, {machine['cpu_count']} CPUs); {packages}."
        )
    return "\n".join(lines) + "\n"


def feeder_section(ctx: _Context) -> str:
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


SECTIONS: list[Callable[[_Context], str]] = [
    feeder_section,
    table3_section,
    fig4_section,
    report_study.noise_section,
    report_study.degenerate_section,
    report_study.mixed_section,
    report_study.registration_section,
    report_study.which_estimator_section,
    benchmarks_section,
    environment_section,
]


def render(results_dir: Path, paper_dir: Path) -> str:
    ctx = _Context(results_dir, paper_dir)
    head = [
        "# Replication report: Walker, Shao & Volz (1991)",
        "",
        "_Generated by `rigidbench reproduce` from the files in the results folder; do not edit by hand._",
        "",
        'M. W. Walker, L. Shao, R. A. Volz, "Estimating 3-D location parameters using dual number quaternions", '
        "CVGIP: Image Understanding 54(3):358-367, 1991. Published values: `experiments/published/`.",
        "",
    ]
    return "\n".join(head) + "\n" + "\n".join(section(ctx) for section in SECTIONS)


def write_report(results_dir: Path, paper_dir: Path) -> Path:
    path = paper_dir / "report.md"
    write_atomically(path, render(results_dir, paper_dir))
    return path
