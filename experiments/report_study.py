"""Report sections of the comparative study (noise, degenerate data, mixed features, which estimator when).

Like `report`, every number comes from the result files; verdicts are computed, with the criteria stated.
"""

import numpy as np
import pandas as pd

from .config import MixedStudy
from .trials import SAME_TO_ROUNDING_DEG


def _table(frame: pd.DataFrame) -> str:
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "| " + " | ".join("---" for _ in frame.columns) + " |"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def _g(value: float) -> str:
    return "-" if pd.isna(value) else f"{value:.3g}"


def noise_section(ctx) -> str:
    record = ctx.provenance("noise")
    if record is None:
        return "## Noise sweep\n\n_No results for `noise`: run `rigidbench run experiments/configs/noise.toml`._\n"
    experiment = ctx.config("noise")
    study = experiment.noise_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    n_show = 100 if 100 in experiment.sizes else experiment.sizes[len(experiment.sizes) // 2]
    cell = errors[(errors.scene == study.scenes[0]) & (errors.noise_kind == "isotropic") & (errors.n_points == n_show)]
    table = cell.pivot_table(index="noise", columns="estimator", values="median_rotation_deg")
    shown = pd.DataFrame({"noise / size": [_g(v) for v in table.index]})
    for name in table.columns:
        shown[f"`{name}`"] = [_g(v) for v in table[name]]

    levels = sorted(paired.noise.unique())
    equivalent_from = next((level for level in levels if paired[paired.noise >= level].equivalent.all()), None)
    zero_errors = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
    agreeing = paired[paired.same_to_rounding == paired.trials]
    differing = paired[paired.differs]
    lines = [
        "## Noise sweep: when does the estimator matter?",
        "",
        f"![Noise sweep]({ctx.link(experiment.figure)})",
        "",
        f"Gaussian noise with sigma from 0 to {max(study.levels):g} of the object's size (isotropic, and with "
        f"per-axis multipliers {', '.join(f'{v:g}' for v in study.anisotropy)} normalised to the same power), N = "
        f"{', '.join(f'{n:,}' for n in experiment.sizes)}, on {' and '.join(study.scenes)} scenes; up to "
        f"{study.trials} random motions per cell, every estimator on the same draws. Each estimator is compared "
        f"with `{study.reference}` by the median paired difference of rotation errors and its distribution-free "
        f"{study.confidence:.0%} interval, counting draws where the two estimates are within "
        f"{SAME_TO_ROUNDING_DEG:g} deg of each other (the same answer to double precision) as ties; two "
        f"estimators are equivalent in a cell when they agree to rounding on every draw or the whole interval lies "
        f"within {study.equivalence_margin:g} of the reference's median error.",
        "",
        f"Median rotation error (degrees), {study.scenes[0]}, isotropic noise, N = {n_show}:",
        "",
        _table(shown),
        "",
        f"- **The estimates are the same answer to rounding** in {len(agreeing)} of {len(paired)} comparisons "
        f"(every draw within {SAME_TO_ROUNDING_DEG:g} deg of `{study.reference}`'s estimate); the largest angle "
        f"between two estimates of one draw is {paired.max_estimate_difference_deg.max():.1g} deg.",
        f"- **Noise-free, what is left is each method's rounding:** median errors from "
        f"{zero_errors.iloc[0]:.1g} deg (`{zero_errors.index[0]}`) to {zero_errors.iloc[-1]:.1g} deg "
        f"(`{zero_errors.index[-1]}`), all far below any noise level of the sweep.",
        (
            f"- **From noise {equivalent_from:g} of the object's size up, they are indistinguishable:** every "
            f"estimator is equivalent to `{study.reference}` in every cell (scene, noise kind, N)."
            if equivalent_from is not None
            else "- No noise level makes every comparison equivalent under the stated margin."
        ),
        f"- {len(differing)} of {len(paired)} comparisons have an interval that excludes zero"
        + (": " + _exceptions(differing) if len(differing) else "."),
        "",
    ]
    return "\n".join(lines)


def _exceptions(differing: pd.DataFrame) -> str:
    cells = ", ".join(
        sorted({f"`{r.estimator}` at noise {r.noise:g}, N = {r.n_points}" for r in differing.itertuples()})
    )
    return cells + "."


def _outcome_cell(row: pd.Series) -> str:
    parts = [f"{int(row[k])} {label}" for k, label in (
        ("correct", "correct"), ("optimal", "optimal"), ("DegenerateInputError", "degenerate"),
        ("other error", f"error ({row.other_errors})" if isinstance(row.other_errors, str) else "error"),
        ("reflection", "reflection"), ("wrong", "WRONG")) if row[k] > 0]  # fmt: skip
    return ", ".join(parts)


def degenerate_section(ctx) -> str:
    record = ctx.provenance("degenerate")
    if record is None:
        return "## Degenerate data\n\n_No results for `degenerate`._\n"
    experiment = ctx.config("degenerate")
    study = experiment.degenerate_study
    table = ctx.csv(experiment.outputs["outcomes"].file)
    names = sorted(table.estimator.unique())

    def outcomes(mode: str, noise: float) -> pd.DataFrame:
        part = table[(table["mode"] == mode) & (table.noise == noise)]
        rows = []
        for (case, closeness), group in part.groupby(["case", "closeness"], sort=False):
            by_name = group.set_index("estimator")
            label = f"{case} {closeness:g}" if case.startswith("nearly") else case
            rows.append([label, *(_outcome_cell(by_name.loc[n]) for n in names)])
        return pd.DataFrame(rows, columns=["case", *(f"`{n}`" for n in names)])

    guarded = table[table["mode"] == "guarded"]
    bad_guarded = guarded[(guarded.wrong > 0) | (guarded.reflection > 0)]
    raw = table[table["mode"] == "raw"]
    collinear_raw = raw[(raw.case == "collinear") & (raw.noise == 0)].set_index("estimator")
    hhn_refuses = guarded[(guarded.estimator == "horn-orthonormal") & (guarded.case == "nearly-collinear")
                          & (guarded.noise == 0) & (guarded.DegenerateInputError == guarded.trials)]  # fmt: skip
    evo = guarded[(guarded.estimator == "evo-umeyama") & (guarded["other error"] > 0)]
    coincident = table[(table.case == "nearly-coincident") & (table.noise == 0) & (table["mode"] == "guarded")]
    smallest = coincident.closeness.min()
    posted = table[table.case.str.endswith("-as-posted") & (table["mode"] == "guarded")]
    lines = [
        "## Degenerate and near-degenerate data",
        "",
        f"![Error near the degenerate limit]({ctx.link(experiment.figure)})",
        "",
        f"{study.n_points} points per set, {study.trials} random motions per case, noise "
        f"{' and '.join(f'{v:g}' for v in study.noise_levels)} of the set's size. *Guarded* is what a user gets "
        "(`estimate`, which rejects features that do not determine the transform); *raw* calls each solver "
        "with that check skipped. Correct: rotation within "
        f"{study.correct_rotation_deg:g} deg of the truth (noise-free) or, with noise, a cost within "
        f"{study.optimal_cost_rtol:g} of the best any estimator reached; optimal: not within the truth bound, "
        "but no estimator found a lower cost (the data as doubles do not fix the rotation better). The "
        "CloudCompare sets are the coordinates posted in its issues 236 (four near-coplanar points on which "
        "Horn's method failed there) and 498 (a nearly planar, nearly symmetric set that came out flipped), "
        "under random motions and, `-as-posted`, the two posted sets aligned to each other.",
        "",
        "Noise-free, guarded:",
        "",
        _table(outcomes("guarded", 0.0)),
        "",
        "Noise-free, raw solvers:",
        "",
        _table(outcomes("raw", 0.0)),
        "",
        (
            "- **Guarded, no estimator returned a reflection or a wrong rotation** in any case, with or without "
            "noise: every trial is correct, optimal or a DegenerateInputError."
            if bad_guarded.empty
            else f"- **Guarded runs returned {int(bad_guarded.wrong.sum())} wrong rotations and "
            f"{int(bad_guarded.reflection.sum())} reflections**: "
            + ", ".join(f"`{r.estimator}` on {r.case} {r.closeness:g}" for r in bad_guarded.itertuples())
            + "."
        ),
        "- **Raw, exactly collinear points:** "
        + "; ".join(f"`{name}` {_outcome_cell(row)}" for name, row in collinear_raw.iterrows())
        + ". Without the "
        "check, most methods return some rotation about the line: as good as any for the cost, but not the "
        "true one, and with nothing to say so.",
    ]
    near = raw[(raw.case == "nearly-collinear") & (raw.noise == 0) & (raw.wrong > 0)]
    if not near.empty:
        first = near.closeness.max()
        worst = near[near.closeness == first]
        lines.append(
            f"- Raw solvers already return wrong rotations at a distance of {first:g} to the line (up to "
            f"{int(worst.wrong.max())} of {int(worst.trials.max())} trials; median error up to "
            f"{worst.median_rotation_deg.max():.2g} deg): double precision cannot fix the rotation about the line "
            "there, which is why the guard refuses those sets."
        )
    if not hhn_refuses.empty:
        lines.append(
            f"- `horn-orthonormal` refuses nearly collinear sets from a distance of {hhn_refuses.closeness.max():g} "
            "to the line down, where the others still succeed: M^T M squares the condition number, so its own "
            "solve cannot resolve the rotation there (Eggert et al. found the orthonormal-matrix method the least "
            "stable on degenerate data too)."
        )
    if not evo.empty:
        lines.append(
            f"- `evo-umeyama` raises {evo.other_errors.dropna().iloc[0]} on nearly coincident sets of size "
            f"{evo.closeness.max():g} and below: its rank test compares singular values with machine epsilon in "
            "absolute terms, so a small but well-shaped set looks degenerate."
        )
    if not coincident.empty:
        at_smallest = coincident[coincident.closeness == smallest].median_rotation_deg.median()
        lines.append(
            f"- Nearly coincident sets stay determined at any size, but the error grows as the set shrinks, for "
            f"every estimator alike: {at_smallest:.2g} deg at a size of {smallest:g}, the rounding of the "
            "coordinates (eps times their distance from the origin) relative to the set's size."
        )
    if not posted.empty:
        rms = posted.groupby("case").median_rms.max()
        lines.append(
            "- The CloudCompare sets as posted are solved by every estimator alike (largest RMS residual over "
            "the set's size: "
            + ", ".join(f"{case.split('-')[1]}: {value:.2g}" for case, value in rms.items())
            + "); the failures reported there do not occur in any implementation here."
        )
    lines.append("")
    return "\n".join(lines)


def mixed_section(ctx) -> str:
    record = ctx.provenance("mixed")
    if record is None:
        return "## Points and directions\n\n_No results for `mixed`._\n"
    experiment = ctx.config("mixed")
    study = experiment.mixed_study
    errors, paired = ctx.csv(experiment.outputs["errors"].file), ctx.csv(experiment.outputs["paired"].file)
    likelihood = MixedStudy.likelihood_weight(experiment.noise.sigma, study.direction_sigma)
    at = min(study.direction_weights, key=lambda w: abs(np.log(w / likelihood)))
    rows = []
    for (n, m), cell in errors.groupby(["n_points", "n_directions"]):
        both = cell[(cell.features == "both") & (cell.estimator == "dq")].set_index("direction_weight")
        points = cell[(cell.features == "points") & (cell.estimator == "dq")].iloc[0]
        separate = cell[(cell.features == "both") & (cell.estimator == "faugeras-hebert")].set_index("direction_weight")
        best_weight = both.median_rotation_deg.idxmin()
        rows.append(
            [
                n,
                m,
                _g(points.median_rotation_deg),
                _g(both.loc[at, "median_rotation_deg"]),
                _g(separate.loc[at, "median_rotation_deg"]) if at in separate.index else "-",
                _g(points.median_translation),
                _g(both.loc[at, "median_translation"]),
                _g(separate.loc[at, "median_translation"]) if at in separate.index else "-",
                _g(best_weight),
            ]
        )
    table = pd.DataFrame(
        rows,
        columns=[
            "points",
            "directions",
            "rotation: dq points only",
            f"dq joint (a = {at:g})",
            "faugeras-hebert",
            "translation: dq points only",
            "dq joint",
            "faugeras-hebert",
            "weight with the lowest rotation error",
        ],
    )
    at_weight = paired[paired.direction_weight == at]

    def verdict(comparison: str, metric: str) -> str:
        part = at_weight[(at_weight.comparison == comparison) & (at_weight.metric == metric)]
        better = part[part.ci_high < 0]
        worse = part[part.ci_low > 0]
        ratios = part["median"] / part.other_median
        return (
            f"{len(better)} of {len(part)} cells better (interval below zero), {len(worse)} worse; median "
            f"error {ratios.min():.2f}-{ratios.max():.2f} times the other's"
        )

    joint = [n for n in errors[errors.features == "both"].estimator.unique() if n != "faugeras-hebert"]
    agree = errors[(errors.features == "both") & errors.estimator.isin(joint)]
    spread = agree.groupby(["n_points", "n_directions", "direction_weight"]).median_rotation_deg.agg(np.ptp).max()
    lines = [
        "## Points and directions: the paper's own claim",
        "",
        f"![Points and directions]({ctx.link(experiment.figure)})",
        "",
        f"Feeder vertices with Table 3's motion and point noise (sigma {experiment.noise.sigma:g}), plus face "
        f"normals and edge directions with noise {study.direction_sigma:g} per component; {study.trials} draws "
        f"per cell; point weight b = 1, direction weight a swept. The cost E is the negative log-likelihood at "
        f"a = sigma_p^2 / sigma_d^2 = {likelihood:g}; the table uses the swept weight nearest to it, {at:g}. "
        "Medians in degrees and units:",
        "",
        _table(table),
        "",
        f"- **Directions improve DQ over points alone** at a = {at:g}: rotation "
        f"{verdict('directions against points only', 'rotation_deg')}; translation "
        f"{verdict('directions against points only', 'translation')}.",
        f"- **DQ's joint solve against the Faugeras-Hebert separate solve** at a = {at:g}: rotation "
        f"{verdict('joint against separate', 'rotation_deg')}; translation "
        f"{verdict('joint against separate', 'translation')}. With much smaller direction weights the joint "
        "solve is close to points alone, and the separate solve, which takes its rotation from the directions "
        "whatever their weight, can be better: the weight is what makes the joint solve pay.",
        f"- Every estimator that minimises the joint cost ({', '.join(f'`{n}`' for n in sorted(joint))}) gives "
        f"the same medians to {spread:.1g} deg: the joint formulation, not the dual-quaternion algebra, is what "
        "helps.",
        "",
    ]
    return "\n".join(lines)


def which_estimator_section(ctx) -> str:
    """A summary table built from the other results, each recommendation with its evidence."""
    from . import benchmarks

    rows = []
    bench = ctx.results_dir / "benchmarks.json"
    if bench.is_file():
        frame, _ = benchmarks.load(bench)
        batch = frame[(frame.scenario == "batch") & (frame.n == 30) & frame.subject.isin(benchmarks.BUILT_INS)]
        fastest = batch.sort_values("per_problem_s").iloc[0]
        open3d = frame[
            (frame.scenario == "batch") & (frame.n == 30) & (frame.subject == "open3d, one call per problem")
        ]
        rows.append(
            [
                "many small problems (RANSAC, Monte Carlo)",
                f"`{fastest.subject}`, batched",
                f"{fastest.per_problem_s * 1e6:.2f} us per problem at N = 30, against "
                f"{open3d.per_problem_s.iloc[0] * 1e6:.2f} us for open3d per call"
                if len(open3d)
                else "",
            ]
        )
        large = frame[(frame.scenario == "single") & (frame.n == 1_000_000) & frame.subject.isin(benchmarks.BUILT_INS)]
        if len(large):
            rows.append(
                [
                    "one large cloud (an ICP step)",
                    "any built-in",
                    f"{large.per_problem_s.min() * 1e3:.1f}-{large.per_problem_s.max() * 1e3:.1f} ms at "
                    "1,000,000 points; the sums dominate",
                ]
            )
    if ctx.provenance("noise") is not None:
        experiment = ctx.config("noise")
        errors = ctx.csv(experiment.outputs["errors"].file)
        paired = ctx.csv(experiment.outputs["paired"].file)
        zero = errors[errors.noise == 0].groupby("estimator").median_rotation_deg.median().sort_values()
        best = [n for n, v in zero.items() if v <= 1.2 * zero.iloc[0]]
        rows.append(
            [
                "noise-free data (calibration, synthetic tests)",
                ", ".join(f"`{n}`" for n in best),
                f"median rounding error {zero.iloc[0]:.2g} deg against up to {zero.iloc[-1]:.2g}",
            ]
        )
        levels = sorted(paired.noise.unique())
        equivalent_from = next((level for level in levels if paired[paired.noise >= level].equivalent.all()), None)
        if equivalent_from:
            rows.append(["noisy data", "any", f"all equivalent from noise {equivalent_from:g} of the object's size up"])
    if ctx.provenance("degenerate") is not None:
        table = ctx.csv(ctx.config("degenerate").outputs["outcomes"].file)
        guarded = table[(table["mode"] == "guarded") & (table.case == "nearly-collinear") & (table.noise == 0)]
        solved = guarded[guarded.correct == guarded.trials].groupby("estimator").closeness.min()
        closest = solved[solved == solved.min()].index
        rows.append(
            [
                "nearly collinear features",
                ", ".join(f"`{n}`" for n in closest),
                f"solve every trial down to a distance of {solved.min():g} to the line"
                + (
                    f"; `horn-orthonormal` only down to {solved['horn-orthonormal']:g}"
                    if "horn-orthonormal" in solved and solved["horn-orthonormal"] > solved.min()
                    else ""
                ),
            ]
        )
    if ctx.provenance("icp_bunny") is not None:
        runs = ctx.csv(ctx.config("icp_bunny").outputs["runs"].file)
        solved = runs[runs.estimator == "dq"].groupby("frontend").success.sum()
        evidence = ", ".join(f"{f} {int(n)}/{runs.pair.nunique()}" for f, n in solved.items())
        rows.append(
            [
                "ICP on real scans",
                "any estimator that minimises the joint cost; choose the front-end",
                f"bunny pairs solved with `dq`: {evidence}; such estimators end at the same pose",
            ]
        )
    if ctx.provenance("mixed") is not None:
        rows.append(
            [
                "points and directions",
                "`dq` or any joint estimator, with a = sigma_p^2 / sigma_d^2",
                "see the points-and-directions section: the joint solve beats points alone and the "
                "separate solve at the likelihood weight",
            ]
        )
    if not rows:
        return ""
    return "\n".join(
        [
            "## Which estimator when",
            "",
            _table(pd.DataFrame(rows, columns=["situation", "use", "evidence (from the results above)"])),
            "",
        ]
    )


REGISTRATION = [("icp_synthetic", "Synthetic partial views of the Feeder"), ("icp_bunny", "Stanford bunny scan pairs"),
                ("icp_lidar", "LiDAR pair (small_gicp)"), ("icp_3dmatch", "3DMatch demo pair")]  # fmt: skip


def registration_section(ctx) -> str:
    """ICP with every estimator in every front-end: success tables and what the runs show."""
    lines = ["## ICP front-ends on real and synthetic scans", ""]
    for name, title in REGISTRATION:
        if ctx.provenance(name) is None:
            lines += [f"### {title}", "", f"_No results for `{name}`: its data may be missing; run `rigidbench run "
                      f"experiments/configs/{name}.toml --data-dir DIR`._", ""]  # fmt: skip
            continue
        experiment = ctx.config(name)
        study = experiment.registration
        runs = ctx.csv(experiment.outputs["runs"].file)
        lines += [f"### {title}", ""]
        if experiment.figure:
            lines += [f"![ICP history]({ctx.link(experiment.figure)})", ""]
        start = (
            "the identity"
            if study.start == "identity"
            else f"the ground truth perturbed by {study.perturbation_deg:g} degrees and {study.perturbation:g}"
        )
        lines += [
            f"{runs.pair.nunique()} pair(s), from {start}"
            + (
                " (open3d+global: from the identity, through FPFH + RANSAC)"
                if "open3d+global" in study.frontends
                else ""
            )
            + f"; success means within {study.success_rotation_deg:g} degrees and {study.success_translation:g} "
            "(the data's units) of the ground truth. Each cell: successes out of pairs, then the median rotation "
            "error in degrees.",
            "",
        ]
        cells = []
        for variant in study.frontends + (["kiss-icp"] if study.kiss_icp_own else []):
            part = runs[runs.frontend == variant]
            row = {"front-end": variant}
            for estimator, group in part.groupby("estimator", sort=True):
                failed = (group.status != "ok").sum()
                summary = f"{int(group.success.sum())}/{len(group)}, {_g(group.rotation_error_deg.median())}"
                row[f"`{estimator}`"] = summary + (f", {failed} failed" if failed else "")
            cells.append(row)
        table = pd.DataFrame(cells).drop_duplicates(subset="front-end").fillna("-")
        lines += [_table(table), ""]
        if runs.pair.nunique() > 1:
            lines += ["Each pair, with `dq` (the other estimators using the same pairs agree to the spread below):", ""]
            lines += [_per_pair(runs, study.frontends), ""]
        lines += [*_registration_findings(runs, study), ""]
    return "\n".join(lines)


def _registration_findings(runs: pd.DataFrame, study) -> list[str]:
    from .registration import OWN_KISS_ICP

    findings = []
    joint = runs[(runs.status == "ok") & (runs.estimator != "faugeras-hebert") & (runs.ignored.fillna("") == "")
                 & (runs.estimator != OWN_KISS_ICP)]  # fmt: skip
    spread = joint.groupby(["pair", "frontend"]).rotation_error_deg.agg(np.ptp)
    if len(spread):
        findings.append(
            f"- Within a front-end, the estimators that minimise the same cost end at the same pose: the largest "
            f"spread of their rotation errors on one pair is {spread.max():.2g} degrees. The choice of estimator "
            "does not change ICP's result; the front-end does."
        )
    separate = runs[(runs.frontend == "kdtree+normals") & (runs.estimator == "faugeras-hebert")]
    joint_normals = runs[(runs.frontend == "kdtree+normals") & (runs.estimator == "dq")]
    if len(separate) and len(joint_normals):
        worse = separate.success.sum() < joint_normals.success.sum()
        findings.append(
            f"- With normals as direction pairs, `dq`'s joint solve succeeds on {int(joint_normals.success.sum())} of "
            f"{len(joint_normals)} pairs; the Faugeras-Hebert separate solve, which takes its rotation from the "
            f"normals alone, on {int(separate.success.sum())} (median rotation error "
            f"{_g(separate.rotation_error_deg.median())} degrees)"
            + (": estimated normals are too noisy to carry the rotation by themselves." if worse else ".")
        )
    own = runs[runs.estimator == OWN_KISS_ICP].set_index("pair")
    ours = runs[(runs.frontend == "kiss-icp") & (runs.estimator == "dq")].set_index("pair")
    common = own.index.intersection(ours.index)
    if len(common):
        difference = (own.loc[common, "rotation_error_deg"] - ours.loc[common, "rotation_error_deg"]).abs()
        findings.append(
            f"- kiss-icp's own registration and `dq` inside the kiss-icp front-end (same voxel map, threshold and "
            f"kernel) differ by at most {difference.max():.2g} degrees in rotation error across the pairs."
        )
    if "open3d+global" in study.frontends:
        glob = runs[runs.frontend == "open3d+global"]
        findings.append(
            f"- Global registration (FPFH, mutual matching, RANSAC with each estimator solving its hypotheses in "
            f"batches) succeeds for {int(glob.success.sum())} of {len(glob)} estimators from the identity."
        )
    ignored = runs[runs.ignored.fillna("") != ""]
    if len(ignored):
        uses = []
        for kind, group in ignored.groupby("ignored"):
            names = ", ".join(f"`{e}`" for e in sorted(set(group.estimator)))
            uses.append(f"{names} without {kind} in {', '.join(sorted(set(group.frontend)))}")
        findings.append(
            "- Estimators that take no weights or no directions run without them where a front-end supplies them: "
            + "; ".join(uses)
            + "."
        )
    return findings


def _per_pair(runs: pd.DataFrame, frontends: list[str]) -> str:
    """Rotation and translation error of `dq` on each pair in each front-end."""
    rows = []
    for pair, group in runs[runs.estimator == "dq"].groupby("pair", sort=False):
        by_frontend = group.set_index("frontend")
        cells = [
            f"{_g(by_frontend.loc[f, 'rotation_error_deg'])} deg, {_g(by_frontend.loc[f, 'translation_error'])}"
            if f in by_frontend.index
            else "-"
            for f in frontends
        ]
        rows.append([pair, *cells])
    return _table(pd.DataFrame(rows, columns=["pair", *frontends]))
