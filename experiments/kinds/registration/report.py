"""The report section and figure of a registration (ICP) experiment, from the result files."""

import numpy as np
import pandas as pd

from ...experiment import Experiment
from ...figures import fit, plt
from ...markdown import g
from ...markdown import table as markdown_table
from ...report_context import ReportContext
from ...stats import SAME_TO_ROUNDING_DEG
from . import OWN_KISS_ICP, VARIANTS

TITLES = {
    "synthetic": "synthetic partial views of the Feeder",
    "stanford-bunny": "Stanford bunny scan pairs",
    "small-gicp": "LiDAR pair (small_gicp)",
    "3dmatch-demo": "3DMatch demo pair",
}


def section(ctx: ReportContext, experiment: Experiment) -> str:
    """ICP with every estimator in every front-end on one dataset: success table and what the runs show."""
    study = experiment.settings.registration
    runs = ctx.csv(experiment.outputs["runs"].file)
    lines = [f"## ICP: {TITLES[study.dataset]} (`{experiment.name}`)", ""]
    if experiment.figure:
        lines += [f"![ICP history]({ctx.link(experiment.figure)})", ""]
    start = (
        "the identity"
        if study.start == "identity"
        else f"the ground truth perturbed by {study.perturbation_deg:g} degrees and {study.perturbation:g}"
    )
    lines += [
        f"{runs.pair.nunique()} pair(s), from {start}"
        + (" (open3d+global: from the identity, through FPFH + RANSAC)" if "open3d+global" in study.frontends else "")
        + f"; success means within {study.success_rotation_deg:g} degrees and {study.success_translation:g} "
        "(the data's units) of the ground truth. Each cell: successes out of pairs, then the median rotation "
        "error in degrees.",
        "",
    ]
    cells = []
    for variant in dict.fromkeys(VARIANTS[v].row_frontend(v) for v in study.frontends):
        part = runs[runs.frontend == variant]
        row = {"front-end": variant}
        for estimator, group in part.groupby("estimator", sort=True):
            failed = (group.status != "ok").sum()
            summary = f"{int(group.success.sum())}/{len(group)}, {g(group.rotation_error_deg.median())}"
            row[f"`{estimator}`"] = summary + (f", {failed} failed" if failed else "")
        cells.append(row)
    table = pd.DataFrame(cells).fillna("-")
    lines += [markdown_table(table), ""]
    if runs.pair.nunique() > 1:
        lines += ["Each pair, with `dq` (the other estimators using the same pairs agree to the spread below):", ""]
        inside = [v for v in study.frontends if not VARIANTS[v].own_registration]  # the ones `dq` runs in
        lines += [_per_pair(runs, inside), ""]
    lines += [*_registration_findings(runs, study), ""]
    return "\n".join(lines)


def _ignores(runs: pd.DataFrame) -> pd.Series:
    """Which runs went without weights or directions a front-end supplied (a column all empty reads as NaN)."""
    return runs.ignored.notna() & (runs.ignored != "")


def _spreads(runs: pd.DataFrame) -> pd.Series:
    """Per pair and front-end, the spread of the rotation errors of the estimators that minimise the joint cost."""
    joint = runs[
        (runs.status == "ok")
        & (runs.estimator != "faugeras-hebert")
        & ~_ignores(runs)
        & (runs.estimator != OWN_KISS_ICP)
    ]
    return joint.groupby(["pair", "frontend"]).rotation_error_deg.agg(np.ptp)


def _joint_spread(runs: pd.DataFrame) -> float:
    spread = _spreads(runs)
    return float(spread.max()) if len(spread) else float("nan")


def _registration_findings(runs: pd.DataFrame, study) -> list[str]:
    findings = []
    spread = _spreads(runs)
    if len(spread):
        same = spread.max() <= SAME_TO_ROUNDING_DEG
        findings.append(
            "- Within a front-end, the estimators that minimise the same cost "
            + ("end at the same pose" if same else "end at different poses")
            + f": the largest spread of their rotation errors on one pair is {spread.max():.2g} degrees"
            + (
                f", within rounding ({SAME_TO_ROUNDING_DEG:g}). The choice of estimator does not change ICP's "
                "result; the front-end does."
                if same
                else f", beyond rounding ({SAME_TO_ROUNDING_DEG:g})."
            )
        )
    separate = runs[(runs.frontend == "kdtree+normals") & (runs.estimator == "faugeras-hebert")]
    joint_normals = runs[(runs.frontend == "kdtree+normals") & (runs.estimator == "dq")]
    if len(separate) and len(joint_normals):
        worse = separate.success.sum() < joint_normals.success.sum()
        findings.append(
            f"- With normals as direction pairs, `dq`'s joint solve succeeds on {int(joint_normals.success.sum())} of "
            f"{len(joint_normals)} pairs; the Faugeras-Hebert separate solve, which takes its rotation from the "
            f"normals alone, on {int(separate.success.sum())} (median rotation error "
            f"{g(separate.rotation_error_deg.median())} degrees)"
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
    ignored = runs[_ignores(runs)]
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
            f"{g(by_frontend.loc[f, 'rotation_error_deg'])} deg, {g(by_frontend.loc[f, 'translation_error'])}"
            if f in by_frontend.index
            else "-"
            for f in frontends
        ]
        rows.append([pair, *cells])
    return markdown_table(pd.DataFrame(rows, columns=["pair", *frontends]))


def draw(table: pd.DataFrame) -> plt.Figure:
    """Rotation error against iteration on the history pair: one panel per front-end, a line per estimator."""
    variants = list(dict.fromkeys(table.frontend))
    figure, axes = plt.subplots(1, len(variants), figsize=(3.4 * len(variants), 3.6), sharey=True, squeeze=False)
    for ax, variant in zip(axes[0], variants, strict=True):
        part = table[table.frontend == variant]
        for i, (name, rows) in enumerate(part.groupby("estimator", sort=True)):
            ax.plot(rows.iteration, rows.rotation_error_deg.clip(lower=1e-4), lw=1, color=f"C{i}", label=name)
        ax.set(yscale="log", xlabel="iteration", title=f"{table.pair.iloc[0]}: {variant}")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("rotation error against the ground truth (deg)")
    axes[0, -1].legend(fontsize=6)
    return fit(figure)


def figure(ctx: ReportContext, experiment: Experiment) -> plt.Figure:

    return draw(ctx.csv(experiment.outputs["history"].file))


def summary(ctx: ReportContext, experiment: Experiment) -> list[list[str]]:
    runs = ctx.csv(experiment.outputs["runs"].file)
    if runs.pair.nunique() < 2:
        return []
    solved = runs[runs.estimator == "dq"].groupby("frontend").success.sum()
    evidence = ", ".join(f"{f} {int(n)}/{runs.pair.nunique()}" for f, n in solved.items())
    same = not _joint_spread(runs) > SAME_TO_ROUNDING_DEG  # no joint runs to compare: nothing says otherwise
    poses = "such estimators end at the same pose" if same else "such estimators end at different poses"
    return [
        [
            f"ICP on {TITLES[experiment.settings.registration.dataset]}",
            "any estimator that minimises the joint cost; choose the front-end" if same else "see the section",
            f"pairs solved with `dq`: {evidence}; {poses}",
        ]
    ]
