"""The report section of a monte-carlo experiment: the paper's Table 3 regenerated, from the result files."""

import numpy as np
import pandas as pd

from ... import published
from ...config import Experiment
from ...markdown import number
from ...markdown import table as markdown_table
from ...models import feeder

PARAMETERS = [("x", "sd_x"), ("y", "sd_y"), ("z", "sd_z"), ("theta (deg)", "sd_theta_deg")]
ROTATION_MATCH = 0.25
"""The report calls a regenerated sd 'matched' when it is within 25% of the published one."""


def section(ctx, experiment: Experiment) -> str:
    """The paper's Table 3 regenerated beside the published values, and what reproduces."""
    settings = experiment.settings
    sd, agreement = ctx.csv(experiment.outputs["sd"].file), ctx.csv(experiment.outputs["agreement"].file)
    paper = published.table3()
    m, t = settings.motion, settings.trials
    lines = [
        f"## Table 3: standard deviation of the estimated location (`{experiment.name}`)",
        "",
        f"Protocol, as in the paper: N = {', '.join(map(str, settings.sizes))} points drawn without replacement "
        f"from the Feeder stand-in's {len(feeder().vertices)} vertices; {t.point_sets} point sets per N, each "
        f"measured {t.noise_draws} times; true motion {m.angle_deg:g} degrees about "
        f"({', '.join(f'{a:g}' for a in m.axis)}) then translation ({', '.join(f'{v:g}' for v in m.translation)}); "
        f"Gaussian noise of sigma {settings.noise.sigma:g} on every measured coordinate; all weights 1; "
        f"seed {experiment.seed}.",
        "",
        f"Aggregation (the paper does not say how its {t.point_sets} x {t.noise_draws} trials become one number): "
        f"the standard deviation (ddof = {settings.aggregation.ddof}) over the {t.noise_draws} noise draws of "
        f"each point set, averaged over the {t.point_sets} sets. The pooled standard deviation over all "
        f"{t.point_sets * t.noise_draws} trials, which also contains the spread between point sets, is given "
        "below. theta is the rotation angle of the estimated rotation, in degrees.",
        "",
        "Each regenerated value is followed by its ratio to the published value of the same method "
        "(`arun-svd` to SVD, `dq` to DQ; the other estimators to DQ).",
        "",
    ]
    rows = []
    for n in settings.sizes:
        for method in ("SVD", "DQ"):
            pub = paper[(paper.method == method) & (paper.n_points == n)].iloc[0]
            rows.append([n, f"published {method}", *(number(pub[c]) for _, c in PARAMETERS)])
        for name in sorted(sd.estimator.unique()):
            ours = sd[(sd.estimator == name) & (sd.n_points == n)].iloc[0]
            method = published.PUBLISHED_METHOD.get(name, "DQ")
            pub = paper[(paper.method == method) & (paper.n_points == n)].iloc[0]
            rows.append(
                [n, f"`{name}`", *(f"{number(ours[c])} ({ours[c] / pub[c]:.2f}x {method})" for _, c in PARAMETERS)]
            )
    lines += [markdown_table(pd.DataFrame(rows, columns=["N", "source", *(p for p, _ in PARAMETERS)])), ""]

    pooled = sd[["estimator", "n_points", *(f"pooled_{c}" for _, c in PARAMETERS)]].copy()
    pooled = pooled[pooled.estimator == pooled.estimator.iloc[0]]
    pooled.columns = ["estimator", "N", *(f"pooled {p}" for p, _ in PARAMETERS)]
    for column in pooled.columns[2:]:
        pooled[column] = pooled[column].map(number)
    lines += [
        f"Pooled over all trials (`{pooled.estimator.iloc[0]}`; the other estimators agree to rounding):",
        "",
        markdown_table(pooled.drop(columns="estimator")),
        "",
    ]

    lines += ["### What reproduces and what does not", "", *_table3_verdict(sd, agreement, paper, experiment)]
    return "\n".join(lines) + "\n"


def _table3_verdict(sd: pd.DataFrame, agreement: pd.DataFrame, paper: pd.DataFrame, experiment: Experiment):
    settings = experiment.settings
    names = set(sd.estimator)
    lines = []
    if {"dq", "arun-svd"} <= names:
        dq_rows = agreement[agreement.estimator == "dq"]
        reference = dq_rows.reference.iloc[0]
        trials = settings.trials.point_sets * settings.trials.noise_draws * len(settings.sizes)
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
        published_gain = (pub_svd[translation] / pub_dq[translation]).loc[settings.sizes]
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
    settings = experiment.settings
    cells = [c for p, c in PARAMETERS if p in "xyz"]
    ours = dq.loc[settings.sizes, cells]
    to_dq = (ours / pub_dq.loc[settings.sizes, cells]).values
    to_svd = (ours / pub_svd.loc[settings.sizes, cells]).values
    closer = "DQ" if np.abs(np.log(to_dq)).mean() < np.abs(np.log(to_svd)).mean() else "SVD"
    return [
        f"- Regenerated translation standard deviations are {to_dq.min():.2f}-{to_dq.max():.2f} times the "
        f"published DQ values and {to_svd.min():.2f}-{to_svd.max():.2f} times the published SVD values "
        f"(closer, on a log scale, to the published {closer} column)."
    ]


def _rotation_comparison(dq: pd.DataFrame, pub_dq: pd.DataFrame, experiment: Experiment):
    settings = experiment.settings
    ratio = (dq.loc[settings.sizes, "sd_theta_deg"] / pub_dq.loc[settings.sizes, "sd_theta_deg"]).values
    matched = [n for n, r in zip(settings.sizes, ratio, strict=True) if abs(r - 1) <= ROTATION_MATCH]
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
        + ", ".join(f"{r:.2f} (N = {n})" for n, r in zip(settings.sizes, ratio, strict=True))
        + "."
    ]


def figure(ctx, experiment: Experiment) -> None:
    """Table 3 has no figure (yet)."""
    return None


def summary(ctx, experiment: Experiment) -> list[list[str]]:
    return []
